"""Fused estimator: the encoder and the motor's electrical equation in one Kalman filter, with
the motor torque ``K i`` as its input and online adaptation of the resistance.

State, at the motor shaft: ``x = (theta, w, tau_L, beta)``; the load torque tau_L (friction,
the hand, the rendered environment: everything but the motor) and beta, the bias of the
back-EMF speed, are random walks.

    theta' = w
    J w'   = K i - tau_L                      (input u = K i, the measured current)
    tau_L' = n_L,     beta' = n_beta          (white, densities S_L and S_beta)

Discretised with the current held over the tick at the mean of its two ends (zero-order hold of
``K (i[k-1] + i[k]) / 2``, exact for the linear model; :func:`estimation.linalg.zoh_discretise`).
Two measurements per tick:

    z1 = counts delta                         = theta + quantisation   (variance delta^2 / 12)
    z2 = (V - R_hat i - L di/dt) / K          = w + beta + noise       (method 1, unfiltered)

with the noise variance of z2 from the current and voltage sensors' noise as method 1 has it,
``((R + L/T)^2 + (L/T)^2) s_i^2 / K^2 + s_V^2 / K^2``. The filter runs at its steady-state gain
(the model is linear and time invariant; the gain is solved at construction from the discrete
Riccati equation), so a tick is a fixed number of multiply-adds.

Why it works: at low frequency the encoder pins the angle, so the speed has no bias whatever
the electrical model's error (beta takes it up); at high frequency the model - the measured
torque through the inertia, and the back-EMF - carries the speed without the encoder's
quantisation and without a differentiator's delay.

Adaptation of R (copper warms about 0.39 % per kelvin): a wrong R_hat biases z2 by
``(R - R_hat) i / K``, and a current-sensor offset i_0 by ``-R i_0 / K``, so beta is, to within the
filter's tracking, ``(R - R_0) i / K + c`` once ``(R_hat - R_0) i / K`` is added back. A
recursive least-squares fit of that line in the low-passed current (regressor ``(i/K, 1)``,
forgetting time ``adapt_time_s``) gives ``R - R_0`` and ``c``; ``R_hat = R_0 + (R - R_0)_hat``,
clipped to [0.5, 2] R_0. Telling R from the offset needs the current to vary (excitation); a
constant current leaves the split to the prior. The speed is unbiased either way; the
adaptation makes the high-frequency part right as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimation import checks
from estimation.base import Estimator, EstimatorSetup
from estimation.linalg import zoh_discretise
from estimation.sample import Sample

__all__ = ["Fused", "FusedParams"]


@dataclass(frozen=True, kw_only=True)
class FusedParams:
    """Tunables of the fused estimator.

    Attributes
    ----------
    load_noise_Nm2_s:
        S_L, spectral density of the load torque's random walk, N^2 m^2 / s.
    bias_noise_rad2_s3:
        S_beta, spectral density of the back-EMF bias's random walk, (rad/s)^2 / s.
    current_noise_A, voltage_noise_V:
        Believed rms noise of the current and voltage readings (the ACS712 and divider defaults).
    adapt_resistance:
        Adapt R online.
    adapt_time_s:
        Forgetting time of the adaptation's least squares (> 0).
    """

    load_noise_Nm2_s: float = 1e-4
    bias_noise_rad2_s3: float = 1.0
    current_noise_A: float = 0.019
    voltage_noise_V: float = 0.005
    adapt_resistance: bool = True
    adapt_time_s: float = 10.0

    def __post_init__(self) -> None:
        checks.positive("load_noise_Nm2_s", self.load_noise_Nm2_s)
        checks.positive("bias_noise_rad2_s3", self.bias_noise_rad2_s3)
        checks.positive("current_noise_A", self.current_noise_A)
        checks.non_negative("voltage_noise_V", self.voltage_noise_V)
        checks.positive("adapt_time_s", self.adapt_time_s)


def steady_gain(phi: np.ndarray, h: np.ndarray, q: np.ndarray, r: np.ndarray, iterations: int = 20000) -> np.ndarray:
    """Steady-state Kalman gain of ``x[k+1] = Phi x[k] + w, z = H x + v`` by iterating the Riccati
    equation from ``P = Q`` until it settles."""
    p = q.copy()
    for _ in range(iterations):
        s = h @ p @ h.T + r
        k = p @ h.T @ np.linalg.inv(s)
        p_post = (np.eye(p.shape[0]) - k @ h) @ p
        p_next = phi @ p_post @ phi.T + q
        if np.allclose(p_next, p, rtol=1e-12, atol=1e-30):
            p = p_next
            break
        p = p_next
    s = h @ p @ h.T + r
    return p @ h.T @ np.linalg.inv(s)


class Fused(Estimator):
    """The Kalman filter of the module docstring; :attr:`resistance_ohm` is its current R."""

    name = "fused"
    Params = FusedParams

    def __init__(self, setup: EstimatorSetup, params: FusedParams | None = None) -> None:
        super().__init__(setup)
        self.params = p = params or FusedParams()
        T, J, K = setup.dt_s, setup.inertia_kgm2, setup.torque_constant_NmA
        R, L = setup.resistance_ohm, setup.inductance_H
        a = np.zeros((4, 4))
        a[0, 1] = 1.0
        a[1, 2] = -1.0 / J
        b = np.array([0.0, 1.0 / J, 0.0, 0.0])
        noise = np.diag([0.0, 0.0, p.load_noise_Nm2_s, p.bias_noise_rad2_s3])
        phi, gamma, q = zoh_discretise(a, b, T, noise)
        # the input is the measured current: its noise (the mean of two readings, s_i / sqrt 2)
        # drives the state through Gamma
        q = q + np.outer(gamma[:, 0], gamma[:, 0]) * (K * p.current_noise_A) ** 2 / 2.0
        h = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 1.0]])
        var_emf = (((R + L / T) ** 2 + (L / T) ** 2) * p.current_noise_A ** 2 + p.voltage_noise_V ** 2) / K**2
        r = np.diag([setup.rad_per_count ** 2 / 12.0, var_emf])
        gain = steady_gain(phi, h, q, r)
        # x[k] = A x[k-1] + B u + G z[k], the predict-correct of the steady filter in one step
        correct = np.eye(4) - gain @ h
        self._A = tuple(tuple(row) for row in (correct @ phi).tolist())
        self._B = tuple((correct @ gamma[:, 0]).tolist())
        self._G = tuple(tuple(row) for row in gain.tolist())
        self._delta = setup.rad_per_count
        self._K, self._inv_K, self._L_over_T, self._R0 = K, 1.0 / K, L / T, R
        self._adapt = p.adapt_resistance
        self._lam = 1.0 - T / p.adapt_time_s
        # the low-pass matching beta's tracking: the adaptation regresses beta on the current
        # filtered alike (first order at the bandwidth sqrt(S_beta / var_emf), clipped to Nyquist)
        fc = min(0.4 / T, math.sqrt(p.bias_noise_rad2_s3 / var_emf) / (2.0 * math.pi))
        self._a_i = 1.0 - math.exp(-2.0 * math.pi * fc * T)
        self.reset()

    def reset(self) -> None:
        self._x0 = self._x1 = self._x2 = self._x3 = 0.0
        self._started = False
        self._i_prev = 0.0
        self._i_f = 0.0
        self.resistance_ohm = self._R0
        # RLS of (R - R0, c): estimate, covariance (symmetric, so three numbers)
        self._th0 = self._th1 = 0.0
        self._p00, self._p01, self._p11 = 1.0, 0.0, 1.0

    def update(self, sample: Sample) -> float:
        i, theta_enc = sample.current_A, sample.counts * self._delta
        if not self._started:
            self._started = True
            self._i_prev = self._i_f = i
            self._x0 = theta_enc
            return 0.0
        # z2 = (V - R_hat i - L di/dt) / K
        z2 = (sample.voltage_V - self.resistance_ohm * i - self._L_over_T * (i - self._i_prev)) * self._inv_K
        # u = K (i[k-1] + i[k]) / 2
        u = 0.5 * self._K * (i + self._i_prev)
        self._i_prev = i
        x0, x1, x2, x3 = self._x0, self._x1, self._x2, self._x3
        (a00, a01, a02, a03), (a10, a11, a12, a13), (a20, a21, a22, a23), (a30, a31, a32, a33) = self._A
        b0, b1, b2, b3 = self._B
        (g00, g01), (g10, g11), (g20, g21), (g30, g31) = self._G
        # x = A x + B u + G z  (the steady filter's predict and correct in one step)
        self._x0 = a00 * x0 + a01 * x1 + a02 * x2 + a03 * x3 + b0 * u + g00 * theta_enc + g01 * z2
        self._x1 = a10 * x0 + a11 * x1 + a12 * x2 + a13 * x3 + b1 * u + g10 * theta_enc + g11 * z2
        self._x2 = a20 * x0 + a21 * x1 + a22 * x2 + a23 * x3 + b2 * u + g20 * theta_enc + g21 * z2
        self._x3 = a30 * x0 + a31 * x1 + a32 * x2 + a33 * x3 + b3 * u + g30 * theta_enc + g31 * z2
        if self._adapt:
            self._adapt_resistance(i)
        return self._x1

    def _adapt_resistance(self, i: float) -> None:
        # y = beta + (R_hat - R0) i_f / K = (R - R0) i_f / K + c, regressor (i_f / K, 1)
        self._i_f += self._a_i * (i - self._i_f)
        f0 = self._i_f * self._inv_K
        y = self._x3 + (self.resistance_ohm - self._R0) * f0
        p00, p01, p11, lam = self._p00, self._p01, self._p11, self._lam
        # recursive least squares with forgetting lambda
        pf0, pf1 = p00 * f0 + p01, p01 * f0 + p11
        denom = lam + f0 * pf0 + pf1
        k0, k1 = pf0 / denom, pf1 / denom
        e = y - (self._th0 * f0 + self._th1)
        self._th0 += k0 * e
        self._th1 += k1 * e
        self._p00 = (p00 - k0 * pf0) / lam
        self._p01 = (p01 - k0 * pf1) / lam
        self._p11 = (p11 - k1 * pf1) / lam
        r = self._R0 + self._th0
        low, high = 0.5 * self._R0, 2.0 * self._R0
        self.resistance_ohm = low if r < low else (high if r > high else r)
