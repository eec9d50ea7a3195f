"""Fused estimator: the encoder and the motor's electrical equation in one Kalman filter, the
measured terminal voltage as its input, with online adaptation of the resistance.

State, at the motor shaft: ``x = (theta, w, i, tau_L, v_d)``. The motor torque ``K i`` drives the
rotor, the voltage drives the current through the electrical equation, and two random walks take
what the model does not know: the load torque tau_L (friction, the hand, the rendered environment:
everything but the motor) and v_d, a voltage disturbance of the electrical equation (a wrong R, a
current-sensor offset, a voltage offset):

    theta' = w
    J w'   = K i - tau_L
    L i'   = V - R i - K w + v_d              (input V, the measured terminal voltage)
    tau_L' = n_L,     v_d' = n_v              (white, densities S_L and S_v)

Discretised exactly (zero-order hold: :func:`scipy.linalg.expm` of the augmented matrix) with V held over the tick that
ends at the sample (a voltage drive holds it so; a current drive's voltage changes only by
``K dw`` within the tick), so the electrical time constant L/R (0.1 ms), far shorter than the
tick, costs nothing in accuracy (an L below ``R T / 20``, or none, is modelled as ``R T / 20``: the
current still settles within the tick, to e^-20, and the discretisation stays finite). Measurements at each tick:

    z1 = counts delta = theta + quantisation            (variance delta^2 / 12)
    z2 = i_measured   = i + current-sensor noise          (variance s_i^2)

The random walks' densities give the process covariance over a tick by Van Loan's method,
``Q = int_0^T e^{A s} S e^{A^T s} ds``. The voltage reading's noise (s_V) enters through the input,
so it is process noise too, ``Gamma Gamma^T s_V^2``, independent of both measurements (another
sensor). The filter runs at its steady-state gain (the model is linear and time invariant; the
gain is solved at construction from the discrete algebraic Riccati equation of the predicted
covariance, :func:`steady_gain`), in predict-correct form:

    p = Phi x + Gamma u,      x = p + G (z - H p)

written out on the model's structure: theta enters only itself, tau_L and v_d are random walks, and
v_d enters the electrical equation as V does, so its column of Phi is Gamma and the prediction takes
``Gamma (u + v_d)`` at once; the adapted resistance's part of ``u`` (below), ``Gamma (R_0 - R_hat)
i_hat``, is folded into the current's column of the coefficients whenever R_hat changes. That is the
same filter to within rounding, in 12 + 10 multiplications a tick.

Why the voltage and not the measured current drives it: the torque ``K i`` the current carries is
known far better from the voltage than from the Hall sensor, ``s_V / R`` = 2.6 mA against
s_i = 19 mA rms, and a current taken as input would put the sensor's 19 mA through the bare
rotor's 1.2e-6 kg m^2 (0.36 rad/s per tick of spurious speed) into the process noise. The current
reading is still what ties the electrical model to the truth: it is what v_d is estimated from.

What it cannot do: for motion the model does not predict (a load torque: the hand, a
dynamometer) the filter is a constant-acceleration Kalman filter on the encoder (tau_L / J is a
random-walk acceleration of density ``S_L / J^2``), plus the back-EMF in the current reading, which
at 19 mA (1.9 rad/s per sample) is less informative than the encoder below Nyquist. ``S_L`` trades
noise at a held speed for delay on load-driven motion, as the Kalman filters' ``q`` do.

Adaptation of R (copper warms about 0.39 % per kelvin). At each sample the current has settled
on the voltage held over the tick that ends there (L/R is a tenth of the tick), so the electrical
equation at sample k reads

    i_measured[k] = (V[k] - K w[k]) / R + i_0 + n_i

a line in ``b = V - K w`` of slope 1/R and intercept i_0, the current-sensor offset. The speed at
the sample instant is taken from the encoder alone, by the central difference
``(theta[k+1] - theta[k-1]) / 2T`` (so each point joins the fit a tick late): no model enters, and
so no belief about R. The noise is in the dependent variable (the current, independent of the
encoder and the voltage reading), and the regressor's (6 mV of voltage, K times the central
difference's 0.5 rad/s) is small against the voltage's excursions, so the fit is not biased by
the current sensor's noise as a fit of V on i would be; what is left of that bias, the
regressor's own noise variance ``s_b^2 = s_V^2 + K^2 delta^2 / (24 T^2)`` (the voltage reading
and the central difference of two independent quantisations), is taken out of the sum of its
squares (never below zero), the classical errors-in-variables correction. An exponentially weighted least-squares fit
(forgetting time ``adapt_time_s``; each tick's V, i and angle are kept, and every
:data:`ADAPT_TICKS` ticks the block's points are summed, in tick order, and the fit solved;
with a ridge of :data:`RIDGE_V2_S` V^2 s pulling the slope to 1/R_0,
so that a constant current, a line through one point, leaves R at R_0) gives
``R_hat = 1 / slope``, clipped to [0.5, 2] R_0. The model takes it as a known input,
``u = V + (R_0 - R_hat) i_hat`` (i_hat the
previous tick's current estimate), so that ``v_d`` only carries the rest (the offset). Telling R
from the offset needs the voltage across R to vary (excitation); the speed is unbiased either
way (the encoder pins it), and the adaptation makes the model right during current changes,
where v_d alone would lag.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm, solve_discrete_are

from estimation import checks
from estimation.base import Estimator, EstimatorSetup
from estimation.errors import ConfigError
from estimation.sample import Sample

__all__ = ["ADAPT_TICKS", "RIDGE_V2_S", "Fused", "FusedParams"]

#: The resistance's least squares is solved once every this many ticks.
ADAPT_TICKS = 10
#: Index in the ring of samples (V, i, theta per slot) of the last slot of a block.
_RING_LAST = 3 * (ADAPT_TICKS + 1)
#: Ridge on the fitted slope, V^2 s: as much weight as 1 s of a voltage across R varying by 0.1 V rms.
RIDGE_V2_S = 1e-2


@dataclass(frozen=True, kw_only=True)
class FusedParams:
    """Tunables of the fused estimator.

    Attributes
    ----------
    load_noise_Nm2_s : float
        S_L, spectral density of the load torque's random walk, N^2 m^2 / s: larger follows a
        load-driven speed change faster and lets more encoder quantisation through. The default
        follows a hand on the handle: with it as the source, the ``wall`` scene's wall stays
        passive, where 1e-6 (the quietest at held speeds) lags the hand's pushes and the wall gives
        back more energy than it took.
    offset_noise_V2_s : float
        S_v, spectral density of the voltage disturbance's random walk, V^2 / s.
    current_noise_A, voltage_noise_V : float
        Believed rms noise of the current and voltage readings: the ACS712's 19 mA, and the
        divider's 5 mV with its 12.2 mV ADC step (``sqrt(5^2 + 12.2^2 / 12)`` = 6.1 mV); A and V.
        Each density and noise is from 1e-30 to 1e30 (:data:`~estimation.checks.NOISE_RANGE`; the
        voltage's may be 0).
    adapt_resistance : bool
        Adapt R online.
    adapt_time_s : float
        Forgetting time of the adaptation's least squares (> 0), s.
    """

    load_noise_Nm2_s: float = 1e-4
    offset_noise_V2_s: float = 1e-4
    current_noise_A: float = 0.019
    voltage_noise_V: float = 0.0061
    adapt_resistance: bool = True
    adapt_time_s: float = 10.0

    def __post_init__(self) -> None:
        for key in ("load_noise_Nm2_s", "offset_noise_V2_s", "current_noise_A", "voltage_noise_V"):
            if not (key == "voltage_noise_V" and checks.finite(key, self.voltage_noise_V) == 0.0):
                checks.between(key, getattr(self, key), *checks.NOISE_RANGE,
                               "a noise whose covariances stay finite numbers")
        checks.positive("adapt_time_s", self.adapt_time_s)
        if not isinstance(self.adapt_resistance, bool):
            raise ConfigError("adapt_resistance", self.adapt_resistance, "true or false")


def model(setup: EstimatorSetup, params: FusedParams) -> tuple[NDArray[np.float64], ...]:
    """The discrete model of the module docstring, state ``x = (theta, w, i, tau_L, v_d)``.

    Parameters
    ----------
    setup : EstimatorSetup
        Tick ``T`` (s) and believed motor (R in ohm, L in H, K in N m/A, J in kg m^2).
    params : FusedParams
        The noise densities and readings' noise.

    Returns
    -------
    phi : ndarray, shape (5, 5)
        ``Phi = e^{A T}``.
    gamma : ndarray, shape (5,)
        ``Gamma = int_0^T e^{A s} ds B``, state per volt held over the tick.
    q : ndarray, shape (5, 5)
        Process covariance over a tick (Van Loan's, plus the voltage reading's
        ``Gamma Gamma^T s_V^2``), in the states' units squared.
    h : ndarray, shape (2, 5)
        Measurement matrix of ``z = (theta, i)``.
    r : ndarray, shape (2, 2)
        Measurement covariance, ``diag(delta^2 / 12, s_i^2)`` in rad^2 and A^2.
    """
    T, J, K = setup.dt_s, setup.inertia_kgm2, setup.torque_constant_NmA
    R, L = setup.resistance_ohm, max(setup.inductance_H, 0.05 * setup.resistance_ohm * setup.dt_s)
    n = 5
    a = np.zeros((n, n))
    # theta' = w;  J w' = K i - tau_L;  L i' = V - R i - K w + v_d
    a[0, 1] = 1.0
    a[1, 2], a[1, 3] = K / J, -1.0 / J
    a[2, 1], a[2, 2], a[2, 4] = -K / L, -R / L, 1.0 / L
    b = np.zeros((n, 1))
    b[2, 0] = 1.0 / L
    h = np.zeros((2, n))
    h[0, 0] = h[1, 2] = 1.0
    # Phi = e^{A T}, Gamma = int_0^T e^{A s} ds B: V held over the tick, from
    # e^{[[A, B], [0, 0]] T} = [[Phi, Gamma], [0, 1]] (scipy.signal.cont2discrete's "zoh", without
    # importing scipy.signal, which costs a second at start-up)
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n] = a, b[:, 0]
    zoh = expm(T * aug)
    phi, g = zoh[:n, :n], zoh[:n, n]
    # Van Loan: e^{[[-A, S], [0, A^T]] T} = [[., F12], [0, F22]], Q = F22^T F12 = int_0^T e^{A s} S e^{A^T s} ds
    van_loan = np.zeros((2 * n, 2 * n))
    van_loan[:n, :n] = -a
    van_loan[:n, n:] = np.diag([0.0, 0.0, 0.0, params.load_noise_Nm2_s, params.offset_noise_V2_s])
    van_loan[n:, n:] = a.T
    f = expm(van_loan * T)
    q = f[n:, n:].T @ f[:n, n:]
    # symmetric to rounding; the voltage reading's noise, held over the tick, drives the state through Gamma
    q = 0.5 * (q + q.T) + np.outer(g, g) * params.voltage_noise_V ** 2
    r = np.diag([setup.rad_per_count ** 2 / 12.0, params.current_noise_A ** 2])
    return phi, g, q, h, r


def steady_gain(phi: NDArray[np.float64], h: NDArray[np.float64], q: NDArray[np.float64],
                r: NDArray[np.float64]) -> NDArray[np.float64]:
    """Steady-state gain of the predict-correct Kalman filter of ``x[k+1] = Phi x[k] + w``,
    ``z = H x + v`` (``w``, ``v`` of covariances ``Q``, ``R``).

    Parameters
    ----------
    phi, h, q, r : ndarray
        ``Phi`` (n, n), ``H`` (m, n), ``Q`` (n, n) and ``R`` (m, m), as :func:`model` returns them.

    Returns
    -------
    ndarray, shape (n, m)
        ``G = P H^T (H P H^T + R)^-1``, ``P`` the predicted (a-priori) covariance in steady
        state, so that the correction is ``x = p + G (z - H p)``.
    """
    # P = Phi P Phi^T - Phi P H^T (H P H^T + R)^-1 H P Phi^T + Q: scipy's DARE in (Phi^T, H^T)
    p = solve_discrete_are(phi.T, h.T, q, r)
    # G = P H^T S^-1, S = H P H^T + R symmetric: G^T = S^-1 H P
    return np.linalg.solve(h @ p @ h.T + r, h @ p).T


def _design(setup: EstimatorSetup, params: FusedParams) -> tuple[NDArray[np.float64], ...]:
    """``Phi``, ``Gamma`` and the steady gain of :func:`model` and :func:`steady_gain`.

    Raises
    ------
    ConfigError
        (key ``steady_gain``, naming the device) if the model or the gain is not finite: at the
        extremes of the ranges of the tick, the encoder, the believed motor and the noises, the
        Riccati equation may have no finite solution.
    """
    why = "it is not finite"
    gain = None
    try:
        # quietly: the numbers' warnings on the way to a failed design are the error's, raised below
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            phi, g, q, h, r = model(setup, params)
            gain = steady_gain(phi, h, q, r)
    except (ValueError, np.linalg.LinAlgError) as error:  # no finite solution, or a model that is not finite
        why = str(error).split(".")[0]
    if gain is None or not (np.isfinite(gain).all() and np.isfinite(phi).all() and np.isfinite(g).all()):
        raise ConfigError("steady_gain", {"tick_s": setup.dt_s, "counts_per_rev": setup.counts_per_rev,
                                          "R": setup.resistance_ohm, "L": setup.inductance_H,
                                          "K": setup.torque_constant_NmA, "J": setup.inertia_kgm2},
                          "a device (tick, encoder, believed motor) and noises the Kalman filter has a finite steady "
                          f"gain for ({why}); run without the fused estimator, or with other noises")
    return phi, g, gain


class Fused(Estimator):
    """The Kalman filter of the module docstring; :attr:`resistance_ohm` is its current R."""

    name = "fused"
    Params = FusedParams

    def __init__(self, setup: EstimatorSetup, params: FusedParams | None = None) -> None:
        super().__init__(setup)
        self.params = p = params or FusedParams()
        phi, g, gain = _design(setup, p)
        # rows 0-2 of Phi, columns 1-3 (theta enters only itself; v_d enters the electrical equation
        # as V does, so its column is Gamma's) and of Gamma; rows 3-4 are the random walks, Phi's identity
        self._phi_gamma = tuple(phi[:3, 1:4].ravel().tolist() + g[:3].tolist())
        self._gain = tuple(gain.ravel().tolist())
        self._delta = setup.rad_per_count
        self._K, self._R0 = setup.torque_constant_NmA, setup.resistance_ohm
        self._adapt = p.adapt_resistance
        self._decay = math.exp(-ADAPT_TICKS * setup.dt_s / p.adapt_time_s)
        self._ridge = RIDGE_V2_S / setup.dt_s
        self._K_over_2T = 0.5 * setup.torque_constant_NmA / setup.dt_s
        k_delta_t = setup.torque_constant_NmA * setup.rad_per_count / setup.dt_s
        self._var_b = p.voltage_noise_V ** 2 + k_delta_t ** 2 / 24.0
        self.reset()

    def reset(self) -> None:
        self._x0 = self._x1 = self._x2 = self._x3 = self._x4 = 0.0
        self._started = False
        self._set_resistance(self._R0)
        # the block's samples, (V, i, theta) per slot: slots 0 and 1 the two ticks before the block,
        # slots 2 .. ADAPT_TICKS + 1 its ticks; the next sample's index in it
        self._ring = [0.0] * (_RING_LAST + 3)
        self._slot = 6
        # the weighted totals of n, b, b^2, i, b i
        self._n = self._sb = self._sbb = self._si = self._sbi = 0.0

    def update(self, sample: Sample) -> float:
        i = sample.current_A
        v = sample.voltage_V
        theta = sample.counts * self._delta
        if not self._started:
            # at rest and in balance: tau_L = K i, v_d = R_0 i - V
            self._started = True
            self._x0, self._x1, self._x2 = theta, 0.0, i
            self._x3, self._x4 = self._K * i, self._R0 * i - v
            # slot 1, the tick before the block, is this one; slot 0 holds its angle too
            ring = self._ring
            ring[2] = theta
            ring[3], ring[4], ring[5] = v, i, theta
            return 0.0
        (f01, f02, f03, f11, f12, f13, f21, f22, f23, g0, g1, g2) = self._coef
        (k00, k01, k10, k11, k20, k21, k30, k31, k40, k41) = self._gain
        x1 = self._x1
        x2 = self._x2
        x3 = self._x3
        x4 = self._x4
        # p = Phi x + Gamma u, u = V + (R_0 - R_hat) i_hat: Gamma (R_0 - R_hat) is in the current's
        # column of the coefficients, and v_d's column is Gamma: Gamma (V + v_d) at once
        u = v + x4
        p0 = self._x0 + f01 * x1 + f02 * x2 + f03 * x3 + g0 * u
        p1 = f11 * x1 + f12 * x2 + f13 * x3 + g1 * u
        p2 = f21 * x1 + f22 * x2 + f23 * x3 + g2 * u
        # x = p + G (z - H p)
        e0 = theta - p0
        e1 = i - p2
        self._x0 = p0 + k00 * e0 + k01 * e1
        self._x1 = w = p1 + k10 * e0 + k11 * e1
        self._x2 = p2 + k20 * e0 + k21 * e1
        self._x3 = x3 + k30 * e0 + k31 * e1
        self._x4 = x4 + k40 * e0 + k41 * e1
        if self._adapt:
            # kept for the block's fit, solved when the block is full
            ring = self._ring
            j = self._slot
            ring[j] = v
            ring[j + 1] = i
            ring[j + 2] = theta
            if j == _RING_LAST:
                self._adapt_resistance()
            else:
                self._slot = j + 3
        return w

    def _adapt_resistance(self) -> None:
        ring = self._ring
        # this block's points, tick k's at slot k + 1 of the ring: b = V[k-1] - K (theta[k] - theta[k-2]) / 2T
        # and x = i[k-1], and their sums of b, b^2, x, b x
        k_over_2t = self._K_over_2T
        bb = bbb = bi = bbi = 0.0
        for j in range(6, _RING_LAST + 3, 3):
            b = ring[j - 3] - k_over_2t * (ring[j + 2] - ring[j - 4])
            x = ring[j - 2]
            bb += b
            bbb += b * b
            bi += x
            bbi += b * x
        # the block's last two ticks are the next one's first two slots
        ring[0], ring[1], ring[2], ring[3], ring[4], ring[5] = ring[_RING_LAST - 3:]
        self._slot = 6
        d = self._decay
        # weighted sums: S = d S + this block's
        self._n = n = d * self._n + ADAPT_TICKS
        self._sb = sb = d * self._sb + bb
        self._sbb = sbb = d * self._sbb + bbb
        self._si = si = d * self._si + bi
        self._sbi = sbi = d * self._sbi + bbi
        # slope of x = s b + i_0 with a ridge rho pulling it to 1/R_0, the regressor's noise n s_b^2
        # taken out of its centred sum of squares (never below zero):
        # s = (Sbi - Sb Si / n + rho / R_0) / (max(Sbb - Sb^2 / n - n s_b^2, 0) + rho)
        spread = sbb - sb * sb / n - n * self._var_b
        rho = self._ridge
        slope = (sbi - sb * si / n + rho / self._R0) / ((spread if spread > 0.0 else 0.0) + rho)
        low, high = 0.5 * self._R0, 2.0 * self._R0
        r = 1.0 / slope if slope > 0.0 else high
        self._set_resistance(low if r < low else (high if r > high else r))

    def _set_resistance(self, r: float) -> None:
        """Take ``R_hat = r``: the input's ``Gamma (R_0 - R_hat) i_hat`` joins the current's column of
        the prediction's coefficients (rows 0-2 of ``Phi``'s columns 1-3, then ``Gamma``)."""
        self.resistance_ohm = r
        dr = self._R0 - r
        (f01, f02, f03, f11, f12, f13, f21, f22, f23, g0, g1, g2) = self._phi_gamma
        self._coef = (f01, f02 + g0 * dr, f03, f11, f12 + g1 * dr, f13, f21, f22 + g2 * dr, f23, g0, g1, g2)
