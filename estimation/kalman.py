"""Kalman filters on the encoder angle: constant-velocity and constant-acceleration models.

Belanger, "Estimation of angular velocity and acceleration from shaft-encoder measurements",
IEEE ICRA 1992.

The angle is measured, ``y[k] = H x[k] + v[k]`` with ``H = [1, 0, ...]`` and the encoder's
quantisation taken as white noise of variance ``R = delta^2 / 12`` (``delta = 2 pi /
counts_per_rev``). The state moves by ``x[k+1] = F x[k] + w[k]``, ``w`` of covariance ``Q``:

* constant velocity (``KalmanCV``), ``x = [angle, speed]``, white acceleration of spectral
  density ``q`` in rad^2/s^3::

      F = [[1, T], [0, 1]]      Q = q [[T^3/3, T^2/2], [T^2/2, T]]

* constant acceleration (``KalmanCA``), ``x = [angle, speed, acceleration]``, white jerk of
  spectral density ``q`` in rad^2/s^5::

      F = [[1, T, T^2/2], [0, 1, T], [0, 0, 1]]
      Q = q [[T^5/20, T^4/8, T^3/6], [T^4/8, T^3/3, T^2/2], [T^3/6, T^2/2, T]]

Each tick: predict ``x = F x``, ``P = F P F^T + Q``; then with ``S = P00 + R`` and
``K = P[:, 0] / S``, correct ``x += K (y - x0)`` and ``P -= K S K^T``, that is ``P0j = Kj R``
and ``Pij -= Ki P0j`` for ``i, j >= 1``. This is the full time-varying filter. Its covariance and
gains do not depend on the measurements, so the recursion of ``P`` (written out in Python floats on
the unique entries of the symmetric covariance) runs once, at construction, from the initial ``P``
until it repeats a value it had one or two ticks before (in floats it ends on a fixed point or a
cycle of two in the last bit: a table of 57 ticks for CV and 135 for CA at the defaults; at most
:data:`MAX_TRANSIENT_TICKS`); the gains of those ticks are kept as a table, and from then on the
last one, the steady gain. Each tick then costs the state update alone, and the estimates are those
of the per-tick recursion to within rounding (bit for bit through the table; CA's ends on a fixed
point, so bit for bit throughout; CV's 2-cycle in the gains' last bit is replaced by one of its
two values). It runs in counts and ticks (``T = 1``, ``R = 1/12 count^2``, ``q`` scaled by
``T^3 / delta^2`` or ``T^5 / delta^2``), which saves the multiplications by ``T``; the speed state
is scaled by ``delta / T`` on output.

Initialisation: at the first sample ``x = [y[0], 0, (0)]`` and ``P = diag(R, 1e3^2, (1e5^2))``:
the angle is the measurement, and the speed (1000 rad/s, about 10^4 rpm) and acceleration
(1e5 rad/s^2) are known to no better than what a haptic motor can reach. The output is 0 at
the first sample; the filter then starts as a finite difference and narrows to its steady
state in about 0.1 s (CV) and 0.2 s (CA).

Default ``q`` (1 kHz, 4096 counts/rev, so ``R = 1.96e-7 rad^2``), computed from the filters'
steady states:

* CV, ``q = 10 rad^2/s^3``: steady gains ``K = [0.489, 161 /s]``, the speed estimate's -3 dB
  bandwidth 76 Hz with no resonance peak, a low-frequency delay of 2.5 ms, and a speed noise
  of 0.085 rad/s rms for white noise of variance R (the finite difference's is
  ``sqrt(2 R) / T = 0.63 rad/s``). Under a constant acceleration ``a`` its speed settles to a
  lag of ``a (K0 / K1 - T / 2)`` (the fixed point of the steady error ``e = (I - K H)(F e + g)``,
  ``g = [a T^2 / 2, a T]``), 2.53 ms times ``a``.
* CA, ``q = 1e5 rad^2/s^5``: steady gains ``K = [0.432, 121 /s, 17022 /s^2]``, the same speed
  noise level (0.077 rad/s rms) and a -3 dB bandwidth of 74 Hz, with no steady error under a
  constant acceleration but a resonance peak of 1.6 (at 37 Hz) in its speed response.

A larger ``q`` widens the bandwidth (about as ``q^(1/4)`` for CV, ``q^(1/6)`` for CA) and lets
more quantisation noise through.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from estimation import checks
from estimation.base import Estimator, EstimatorSetup
from estimation.sample import Sample

__all__ = ["MAX_TRANSIENT_TICKS", "KalmanCA", "KalmanCAParams", "KalmanCV", "KalmanCVParams"]

#: Initial standard deviation of the speed state, rad/s.
SPEED_STD0_RAD_S = 1e3
#: Initial standard deviation of the acceleration state (CA), rad/s^2.
ACCEL_STD0_RAD_S2 = 1e5
#: Longest gain table: a covariance that has not repeated by then keeps its last gain.
MAX_TRANSIENT_TICKS = 100_000


@dataclass(frozen=True, kw_only=True)
class KalmanCVParams:
    """Tunables of the constant-velocity Kalman filter.

    Attributes
    ----------
    process_noise_rad2_s3 : float
        Spectral density q of the white acceleration in rad^2/s^3 (1e-30 to 1e30).
    """

    process_noise_rad2_s3: float = 10.0

    def __post_init__(self) -> None:
        checks.between("process_noise_rad2_s3", self.process_noise_rad2_s3, *checks.NOISE_RANGE,
                       "a noise density whose covariances stay finite numbers")


@dataclass(frozen=True, kw_only=True)
class KalmanCAParams:
    """Tunables of the constant-acceleration Kalman filter.

    Attributes
    ----------
    process_noise_rad2_s5 : float
        Spectral density q of the white jerk in rad^2/s^5 (1e-30 to 1e30).
    """

    process_noise_rad2_s5: float = 1e5

    def __post_init__(self) -> None:
        checks.between("process_noise_rad2_s5", self.process_noise_rad2_s5, *checks.NOISE_RANGE,
                       "a noise density whose covariances stay finite numbers")


def gain_schedule(step: Callable[[tuple[float, ...]], tuple[tuple[float, ...], tuple[float, ...]]],
                  p0: tuple[float, ...]) -> list[tuple[float, ...]]:
    """The gains of the covariance recursion ``P, K = step(P)`` from ``P = p0``, one per tick, until
    ``P`` repeats its value of one or two ticks before (or :data:`MAX_TRANSIENT_TICKS` ticks); the
    last gain is the steady one."""
    gains = []
    before, p = None, p0
    for _ in range(MAX_TRANSIENT_TICKS):
        p_next, k = step(p)
        gains.append(k)
        if p_next in (p, before):
            break
        before, p = p, p_next
    return gains


class KalmanCV(Estimator):
    """Two-state (angle, speed) Kalman filter with white acceleration.

    Attributes
    ----------
    gain_table : list of tuple of float
        The gains ``(K0, K1)`` of ticks 1, 2, ... in counts and ticks (``K1`` per tick), until the
        covariance repeats; the last is the steady gain, used from then on.
    """

    name = "kalman-cv"
    Params = KalmanCVParams

    def __init__(self, setup: EstimatorSetup, params: KalmanCVParams | None = None) -> None:
        super().__init__(setup)
        self.params = params or KalmanCVParams()
        t = setup.dt_s
        delta = setup.rad_per_count
        # in counts and ticks: q' = q T^3 / delta^2 counts^2/tick^3, R = 1/12 counts^2
        q = self.params.process_noise_rad2_s3 * t ** 3 / delta ** 2
        self._scale = delta / t
        r = 1.0 / 12.0
        # Q = q [[T^3/3, T^2/2], [T^2/2, T]], T = 1
        q00, q01, q11 = q / 3.0, q / 2.0, q

        def step(p: tuple[float, ...]) -> tuple[tuple[float, ...], tuple[float, ...]]:
            p00, p01, p11 = p
            # P = F P F^T + Q
            p00 = p00 + p01 + p01 + p11 + q00
            p01 = p01 + p11 + q01
            # S = P00 + R, K = P[:, 0] / S
            inv_s = 1.0 / (p00 + r)
            k0 = p00 * inv_s
            k1 = p01 * inv_s
            # P -= K S K^T: P11 -= K1 P01 (P11 with its Q); P0j = Pj0 R / S = Kj R
            return (k0 * r, k1 * r, p11 + q11 - k1 * p01), (k0, k1)

        # P = diag(R, sigma_w0^2) at the first sample; the table's gains serve ticks 1, 2, ...
        self.gain_table = gain_schedule(step, (r, 0.0, (SPEED_STD0_RAD_S / self._scale) ** 2))
        self._transient = len(self.gain_table)
        self._k0, self._k1 = self.gain_table[-1]
        self.reset()

    def reset(self) -> None:
        self._x0 = self._x1 = 0.0
        self._tick = 0  # samples taken, up to the end of the gain table

    def update(self, sample: Sample) -> float:
        y = sample.counts
        n = self._tick
        if n > self._transient:
            k0 = self._k0
            k1 = self._k1
        elif n:
            k0, k1 = self.gain_table[n - 1]
            self._tick = n + 1
        else:
            # x = [y0, 0]
            self._x0 = float(y)
            self._x1 = 0.0
            self._tick = 1
            return 0.0
        x1 = self._x1
        # x = F x
        x0 = self._x0 + x1
        # x += K (y - H x)
        e = y - x0
        self._x0 = x0 + k0 * e
        self._x1 = x1 = x1 + k1 * e
        return self._scale * x1


class KalmanCA(Estimator):
    """Three-state (angle, speed, acceleration) Kalman filter with white jerk.

    Attributes
    ----------
    gain_table : list of tuple of float
        The gains ``(K0, K1, K2)`` of ticks 1, 2, ... in counts and ticks (``K1`` per tick, ``K2``
        per tick^2), until the covariance repeats; the last is the steady gain, used from then on.
    """

    name = "kalman-ca"
    Params = KalmanCAParams

    def __init__(self, setup: EstimatorSetup, params: KalmanCAParams | None = None) -> None:
        super().__init__(setup)
        self.params = params or KalmanCAParams()
        t = setup.dt_s
        delta = setup.rad_per_count
        # in counts and ticks: q' = q T^5 / delta^2 counts^2/tick^5, R = 1/12 counts^2
        q = self.params.process_noise_rad2_s5 * t ** 5 / delta ** 2
        self._scale = delta / t
        r = 1.0 / 12.0
        # Q = q [[T^5/20, T^4/8, T^3/6], [T^4/8, T^3/3, T^2/2], [T^3/6, T^2/2, T]], T = 1
        q00, q01, q02, q11, q12, q22 = q / 20.0, q / 8.0, q / 6.0, q / 3.0, q / 2.0, q

        def step(p: tuple[float, ...]) -> tuple[tuple[float, ...], tuple[float, ...]]:
            p00, p01, p02, p11, p12, p22 = p
            # A = F P (the entries needed), then P = A F^T + Q, F = [[1, 1, 1/2], [0, 1, 1], [0, 0, 1]]
            a01 = p01 + p11 + 0.5 * p12
            a02 = p02 + p12 + 0.5 * p22
            a12 = p12 + p22
            p00 = p00 + p01 + 0.5 * p02 + a01 + 0.5 * a02 + q00
            p01 = a01 + a02 + q01
            p02 = a02 + q02
            p11 = p11 + p12 + a12 + q11
            p12 = a12 + q12
            p22 = p22 + q22
            # S = P00 + R, K = P[:, 0] / S
            inv_s = 1.0 / (p00 + r)
            k0 = p00 * inv_s
            k1 = p01 * inv_s
            k2 = p02 * inv_s
            # P -= K S K^T: Pij -= Ki P0j for i, j >= 1; P0j = Pj0 R / S = Kj R
            return ((k0 * r, k1 * r, k2 * r, p11 - k1 * p01, p12 - k1 * p02, p22 - k2 * p02),
                    (k0, k1, k2))

        # P = diag(R, sigma_w0^2, sigma_a0^2) at the first sample
        p0 = (r, 0.0, 0.0, (SPEED_STD0_RAD_S * t / delta) ** 2, 0.0, (ACCEL_STD0_RAD_S2 * t * t / delta) ** 2)
        self.gain_table = gain_schedule(step, p0)
        self._transient = len(self.gain_table)
        self._k0, self._k1, self._k2 = self.gain_table[-1]
        self.reset()

    def reset(self) -> None:
        self._x0 = self._x1 = self._x2 = 0.0
        self._tick = 0  # samples taken, up to the end of the gain table

    def update(self, sample: Sample) -> float:
        y = sample.counts
        n = self._tick
        if n > self._transient:
            k0 = self._k0
            k1 = self._k1
            k2 = self._k2
        elif n:
            k0, k1, k2 = self.gain_table[n - 1]
            self._tick = n + 1
        else:
            # x = [y0, 0, 0]
            self._x0 = float(y)
            self._x1 = self._x2 = 0.0
            self._tick = 1
            return 0.0
        x1 = self._x1
        x2 = self._x2
        # x = F x, F = [[1, 1, 1/2], [0, 1, 1], [0, 0, 1]]
        x0 = self._x0 + x1 + 0.5 * x2
        x1 = x1 + x2
        # x += K (y - H x)
        e = y - x0
        self._x0 = x0 + k0 * e
        self._x1 = x1 = x1 + k1 * e
        self._x2 = x2 + k2 * e
        return self._scale * x1
