"""Least-squares polynomial fit over a sliding window, differentiated at the newest sample.

Brown, Schneider and Mulligan, "Analysis of algorithms for velocity estimation from discrete
position versus time data", IEEE Trans. Industrial Electronics 39(1), 1992.

A polynomial of degree ``p`` (1 or 2) in the time ``x = -i T`` is fitted by least squares to the
last ``L = window`` samples ``c[k-i]``, ``i = 0..L-1`` (equally spaced at the tick ``T``), and
its derivative at the newest sample is the estimate. With ``V[i, r] = (-i)^r`` the fit is
``a = (V^T V)^-1 V^T c`` and the speed is ``delta a_1 / T``, a fixed FIR filter on the counts:

    w = delta / T  sum_{i=0..L-1} h_i c[k-i],   h_i = sum_r (V^T V)^-1[1, r] (-i)^r

Degree 1 gives ``h_i = 6 (L - 1 - 2i) / (L (L^2 - 1))``: the slope of the regression line, which
on a parabola of acceleration ``a`` lags by exactly ``a (L - 1) T / 2`` (the speed at the
window's centre, 7 ms at the default L = 15). Degree 2 is exact on a parabola, at about four
times the noise of degree 1 (3.8 at L = 15: 0.10 against 0.026 rad/s rms for white noise of
variance delta^2 / 12 at 1 kHz and 4096 counts/rev).

Choices made here:

* The weights ``h_i`` are a polynomial of degree ``p`` in the lag ``i``, ``h_i = sum_r g_r i^r``,
  so the FIR sum is ``sum_r g_r S_r`` with the sliding power sums ``S_r = sum_i i^r c[k-i]``.
  These are updated in O(1) per tick from the count leaving the ring buffer,

      S2' = S2 + 2 S1 + S0 - L^2 c[k-L],   S1' = S1 + S0 - L c[k-L],   S0' = S0 + c[k] - c[k-L]

  in exact integer arithmetic (no drift, whatever the counts' size), and ``g_r`` are kept as
  integers over a common denominator ``D``, computed exactly (fractions) at construction:
  ``w = (delta / T) (sum_r G_r S_r / D)``. This is the dot product of the FIR filter, without a
  Python loop over the window; :attr:`LeastSquares.fir_weights` gives the weights ``h_i``.
  On a ramp of whole counts the result is the finite difference's number bit for bit.
* Until the window is full the fit is over the ``m < L`` samples seen, with degree
  ``min(p, m - 1)`` and the weights of that length (precomputed for every length); the output
  is 0 on the first sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from numpy.typing import NDArray

from estimation import checks
from estimation.base import Estimator, EstimatorSetup
from estimation.errors import ConfigError
from estimation.sample import Sample

__all__ = ["LeastSquares", "LeastSquaresParams"]


@dataclass(frozen=True, kw_only=True)
class LeastSquaresParams:
    """Tunables of the least-squares fit.

    Attributes
    ----------
    window : int
        Samples fitted, L (integer >= 2 for degree 1, >= 3 for degree 2).
    degree : int
        Degree of the polynomial, 1 or 2.
    """

    window: int = 15
    degree: int = 1

    def __post_init__(self) -> None:
        if self.degree not in (1, 2):
            raise ConfigError("degree", self.degree, "1 or 2")
        checks.integer_between("window", self.window, self.degree + 1, checks.MAX_WINDOW,
                               "samples kept and fitted every tick")


def _power_sum(n: int, p: int) -> int:
    """``sum_{i<n} i^p`` for ``p`` from 0 to 4, in closed form (Faulhaber's): a window's normal
    matrix in O(1), not O(n), so that building the estimator's table of every window up to
    :data:`~estimation.checks.MAX_WINDOW` stays a fraction of a second."""
    if p == 0:
        return n
    if p == 1:
        return n * (n - 1) // 2
    if p == 2:
        return (n - 1) * n * (2 * n - 1) // 6
    if p == 3:
        return (n * (n - 1) // 2) ** 2
    return (n - 1) * n * (2 * n - 1) * (3 * n * n - 3 * n - 1) // 30


def slope_coefficients(length: int, degree: int) -> list[Fraction]:
    """``g_r``, r = 0..2, such that the fitted slope in counts per tick is ``sum_r g_r S_r``.

    ``S_r = sum_{i<length} i^r c[k-i]``; the fit is of the given degree (``< length``) in
    ``x = -i``. Exact: solves ``(V^T V) z = e_1`` in fractions, ``g_r = (-1)^r z_r``.
    """
    g = [Fraction(0)] * 3
    if degree < 1:
        return g
    size = degree + 1
    # normal matrix N[r][s] = sum_i (-i)^(r+s), augmented with e_1
    rows = [[Fraction((-1) ** (r + s) * _power_sum(length, r + s)) for s in range(size)]
            + [Fraction(int(r == 1))] for r in range(size)]
    for col in range(size):
        pivot = next(r for r in range(col, size) if rows[r][col] != 0)
        rows[col], rows[pivot] = rows[pivot], rows[col]
        inv = 1 / rows[col][col]
        rows[col] = [v * inv for v in rows[col]]
        for r in range(size):
            if r != col and rows[r][col] != 0:
                f = rows[r][col]
                rows[r] = [v - f * w for v, w in zip(rows[r], rows[col], strict=True)]
    for r in range(size):
        g[r] = rows[r][size] * (-1) ** r
    return g


class LeastSquares(Estimator):
    """Derivative at the newest sample of the least-squares polynomial over the last ``window`` samples."""

    name = "least-squares"
    Params = LeastSquaresParams

    def __init__(self, setup: EstimatorSetup, params: LeastSquaresParams | None = None) -> None:
        super().__init__(setup)
        self.params = params or LeastSquaresParams()
        p = self.params
        length = p.window
        self._len = length
        self._len2 = length * length
        self._quadratic = p.degree == 2
        self._scale = setup.rad_per_count / setup.dt_s
        # per number of samples m = 1..L (index m): integer G0, G1, G2 and the denominator D
        self._coefs: list[tuple[int, int, int, int]] = [(0, 0, 0, 1)]
        for m in range(1, length + 1):
            g = slope_coefficients(m, min(p.degree, m - 1))
            d = math.lcm(*(x.denominator for x in g))
            self._coefs.append((*(int(x * d) for x in g), d))
        self._ring = [0] * length
        self.reset()

    @property
    def fir_weights(self) -> NDArray[np.float64]:
        """The full window's FIR weights in rad/s per count, newest sample first (``h_i delta / T``)."""
        g0, g1, g2, d = self._coefs[self._len]
        i = np.arange(self._len)
        return self._scale * (g0 + g1 * i + g2 * i * i) / d

    def reset(self) -> None:
        for k in range(self._len):
            self._ring[k] = 0
        self._pos = 0  # ring slot of the oldest sample, overwritten next
        self._seen = 0  # samples held, saturating at L
        self._s0 = self._s1 = self._s2 = 0

    def update(self, sample: Sample) -> float:
        c = sample.counts
        ring = self._ring
        pos = self._pos
        # c[k-L], zero while the window fills
        old = ring[pos]
        ring[pos] = c
        length = self._len
        self._pos = pos + 1 if pos + 1 < length else 0
        m = self._seen
        if m < length:
            m += 1
            self._seen = m
        g0, g1, g2, d = self._coefs[m]
        s0 = self._s0
        s1 = self._s1
        if self._quadratic:
            # S2' = S2 + 2 S1 + S0 - L^2 c[k-L]
            self._s2 = s2 = self._s2 + s1 + s1 + s0 - self._len2 * old
            # S1' = S1 + S0 - L c[k-L];  S0' = S0 + c[k] - c[k-L]
            self._s1 = s1 = s1 + s0 - length * old
            self._s0 = s0 = s0 + c - old
            # w = delta / T * (G0 S0 + G1 S1 + G2 S2) / D
            return self._scale * ((g0 * s0 + g1 * s1 + g2 * s2) / d)
        self._s1 = s1 = s1 + s0 - length * old
        self._s0 = s0 = s0 + c - old
        return self._scale * ((g0 * s0 + g1 * s1) / d)
