"""Small dense linear algebra used at construction time (never per tick)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["expm", "steady_gain", "zoh_discretise"]


def expm(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Matrix exponential by scaling and squaring of a 20-term Taylor series (small matrices)."""
    norm = float(np.abs(a).sum(axis=1).max()) if a.size else 0.0
    squarings = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0.5 else 0
    x = a / 2.0**squarings
    term = np.eye(a.shape[0])
    total = term.copy()
    for k in range(1, 20):
        term = term @ x / k
        total = total + term
    for _ in range(squarings):
        total = total @ total
    return total


def zoh_discretise(a: NDArray[np.float64], b: NDArray[np.float64], dt: float,
                   noise: NDArray[np.float64] | None = None) -> tuple[NDArray, NDArray, NDArray | None]:
    """``x' = A x + B u + w`` (``w`` white, spectral density ``noise``) held over ``dt``:
    ``Phi = e^{A dt}``, ``Gamma = int_0^dt e^{A s} ds B`` and, if ``noise`` is given, the discrete
    process covariance by Van Loan's method."""
    n = a.shape[0]
    b = b.reshape(n, -1)
    m = b.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a
    aug[:n, n:] = b
    e = expm(aug * dt)
    phi, gamma = e[:n, :n], e[:n, n:]
    if noise is None:
        return phi, gamma, None
    van_loan = np.zeros((2 * n, 2 * n))
    van_loan[:n, :n] = -a
    van_loan[:n, n:] = noise
    van_loan[n:, n:] = a.T
    f = expm(van_loan * dt)
    q = f[n:, n:].T @ f[:n, n:]
    return phi, gamma, 0.5 * (q + q.T)


def steady_gain(phi: NDArray[np.float64], h: NDArray[np.float64], q: NDArray[np.float64],
                r: NDArray[np.float64], iterations: int = 20000) -> NDArray[np.float64]:
    """Steady-state Kalman gain of ``x[k+1] = Phi x[k] + w, z = H x + v`` (predict, then correct with
    ``K = P H^T (H P H^T + R)^-1``), by iterating the Riccati equation from ``P = Q`` until it settles."""
    p = q.copy()
    eye = np.eye(p.shape[0])
    for _ in range(iterations):
        k = p @ h.T @ np.linalg.inv(h @ p @ h.T + r)
        p_next = phi @ ((eye - k @ h) @ p) @ phi.T + q
        settled = np.allclose(p_next, p, rtol=1e-12, atol=1e-30)
        p = p_next
        if settled:
            break
    return p @ h.T @ np.linalg.inv(h @ p @ h.T + r)
