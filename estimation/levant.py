"""Levant's robust exact differentiator (the first-order, super-twisting form), discretised implicitly.

Levant, "Robust exact differentiation via sliding mode technique", Automatica 34(3), 1998. With
``f`` the encoder angle (counts times ``delta = 2 pi / counts_per_rev``) and ``C`` a bound on
``|f''|`` (the shaft's acceleration):

    z0' = z1 - lambda |z0 - f|^(1/2) sign(z0 - f)
    z1' = -alpha sign(z0 - f)

with ``alpha = 1.1 C`` and ``lambda = 1.5 sqrt(C)`` (the paper's choice). The output is ``z1``, the
velocity estimate.

Discretisation: implicit (backward) Euler, one step of ``h = T`` per tick, the sign taken as the
set-valued ``Sgn`` at the new instant (Acary and Brogliato, "Implicit Euler numerical scheme and
chattering-free implementation of sliding mode systems", Systems & Control Letters 59, 2010; for
the super-twisting form, Brogliato, Polyakov and Efimov, IEEE TAC 65(8), 2020; for differentiators,
Mojallizadeh, Brogliato and Acary, Int. J. Robust Nonlinear Control 31, 2021). With
``sigma = z0[k] - f[k]`` and ``s[k] in Sgn(sigma[k])``:

    z1[k] = z1[k-1] - T alpha s[k]
    z0[k] = z0[k-1] + T z1[k] - T lambda |sigma[k]|^(1/2) s[k]

so that, with ``xi = z0[k-1] + T z1[k-1] - f[k]`` (where the explicit prediction lands),
``sigma + (alpha T^2 + lambda T |sigma|^(1/2)) s = xi``, which has one solution:

* ``|xi| <= alpha T^2`` (the sliding set): ``sigma = 0``, so ``z0[k] = f[k]`` and
  ``z1[k] = (f[k] - z0[k-1]) / T``;
* otherwise ``s = sign(xi)``, ``|sigma|^(1/2) = r`` the positive root of
  ``r^2 + lambda T r = |xi| - alpha T^2``, ``z1[k] = z1[k-1] - alpha T s``, ``z0[k] = f[k] + s r^2``.

No chattering: the explicit Euler steps of an earlier version jumped ``z1`` by ``alpha h`` every
step and, with ``f`` held over the tick, settled below the speed; here ``z1`` moves only as ``f``
does. Its analytic cases (tested):

* a constant: ``z1 = 0`` exactly;
* a ramp: exact once converged (from rest ``z1`` climbs at ``alpha`` until it has caught the slope;
  at once if the slope is below ``alpha T``);
* a parabola with ``|f''| <= C``: its second difference ``f'' T^2`` is inside ``alpha T^2``, the
  differentiator stays in the sliding set, and ``z1`` is the backward difference, which lags the
  derivative by ``f'' T / 2 <= C T / 2``; beyond ``alpha`` it slews at ``alpha`` and falls behind.

So on any sampled signal whose second difference stays within ``alpha T^2`` this differentiator *is*
the finite difference, bit for bit (it works in counts: ``z0 = f`` is a whole count, the difference
exact), and it departs from it only where the samples jump by more than the acceleration bound allows
(it then limits the estimate's change to ``alpha T`` per tick). The encoder's quantisation makes
second differences of a count or two on smooth motion, inside ``alpha T^2`` once ``C`` exceeds about
``2 delta / (1.1 T^2)`` = 2.8e3 rad/s^2. That is Levant's accuracy limit showing: with noise ``eps``
no differentiator does better than order ``sqrt(C eps)``, and at ``eps`` of a count and the ``C`` a
haptic device needs, that is the one-tick difference's ``delta / T``. A smaller ``C`` smooths the
quantisation but no longer bounds the motion (it slews on faster accelerations).

Default ``C``: the bench device's acceleration bound under its current drive,
``K I_max / J = 23.4 mN m/A x 3 A / 1.23e-6 kg m^2 = 5.7e4 rad/s^2`` (rotor and handle, no hand),
rounded up to 6e4 rad/s^2, above what the velocity experiment's 2 V sinusoids reach (the true
speed's largest change in a tick).
At the first sample ``z0 = f[0]``, ``z1 = 0`` and the output is 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from estimation import checks
from estimation.base import Estimator, EstimatorSetup
from estimation.sample import Sample

__all__ = ["Levant", "LevantParams"]


@dataclass(frozen=True, kw_only=True)
class LevantParams:
    """Tunables of Levant's differentiator.

    Attributes
    ----------
    accel_bound_rad_s2 : float
        Bound C on the shaft's acceleration in rad/s^2 (> 0, at most 1e15); the default is the bench device's,
        ``K I_max / J`` rounded up (module docstring).
    """

    accel_bound_rad_s2: float = 6e4

    def __post_init__(self) -> None:
        checks.positive("accel_bound_rad_s2", self.accel_bound_rad_s2)
        checks.between("accel_bound_rad_s2", self.accel_bound_rad_s2, 0.0, 1e15,
                       "an acceleration whose gains, in counts and ticks, stay finite numbers")


class Levant(Estimator):
    """``z1`` of Levant's differentiator, one implicit Euler step per tick on the encoder angle."""

    name = "levant"
    Params = LevantParams

    def __init__(self, setup: EstimatorSetup, params: LevantParams | None = None) -> None:
        super().__init__(setup)
        self.params = params or LevantParams()
        c = self.params.accel_bound_rad_s2
        t = setup.dt_s
        delta = setup.rad_per_count
        self._scale = delta / t
        # in counts and ticks (z0 in counts, v = T z1 / delta in counts per tick):
        # a = alpha T^2 / delta, l = lambda T / sqrt(delta), alpha = 1.1 C, lambda = 1.5 sqrt(C)
        self._a = 1.1 * c * t * t / delta
        self._l = 1.5 * math.sqrt(c) * t / math.sqrt(delta)
        self._l2 = self._l * self._l
        self.reset()

    def reset(self) -> None:
        self._z0 = 0.0
        self._v = 0.0  # T z1 / delta
        self._started = False

    def update(self, sample: Sample) -> float:
        f = float(sample.counts)
        if not self._started:
            self._z0 = f
            self._v = 0.0
            self._started = True
            return 0.0
        z0 = self._z0
        v = self._v
        # xi = z0[k-1] + T z1[k-1] - f[k]
        xi = z0 + v - f
        a = self._a
        if -a <= xi <= a:
            # sliding: sigma = 0, z0 = f, z1 = (f - z0[k-1]) / T
            v = f - z0
            self._z0 = f
        else:
            # r^2 + l r = |xi| - a, r = |sigma|^(1/2) >= 0 (the root without cancellation);
            # z1 -= alpha T s, z0 = f + s r^2
            if xi > 0.0:
                d = xi - a
                r = 2.0 * d / (self._l + math.sqrt(self._l2 + 4.0 * d))
                v -= a
                self._z0 = f + r * r
            else:
                d = -xi - a
                r = 2.0 * d / (self._l + math.sqrt(self._l2 + 4.0 * d))
                v += a
                self._z0 = f - r * r
        self._v = v
        return self._scale * v
