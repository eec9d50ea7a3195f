"""Levant's robust exact differentiator (the first-order sliding-mode, super-twisting form).

Levant, "Robust exact differentiation via sliding mode technique", Automatica 34(3), 1998.
With ``f`` the encoder angle (counts times ``delta = 2 pi / counts_per_rev``) and ``C`` a bound
on ``|f''|`` (the shaft's acceleration):

    z0' = u,   u = z1 - lambda |z0 - f|^(1/2) sign(z0 - f)
    z1' = -alpha sign(z0 - f)

with ``alpha = 1.1 C`` and ``lambda = 1.5 sqrt(C)`` (the paper's choice for ``C``). The output is
``z1``, the velocity estimate. For ``f`` exact, ``z1 = f'`` after a finite time; for ``f`` with
noise of amplitude ``eps`` (here the encoder's quantisation and hold) the error is of order
``sqrt(C eps)``, so a larger ``C`` follows faster accelerations and lets more noise through.

Choices made here:

* The differential equations are integrated by explicit Euler with ``substeps`` equal steps of
  ``h = T / substeps`` per tick, ``f`` held at the tick's sample: the update at tick ``k`` runs
  over the tick that ends at sample ``k`` with ``f = f[k]``, so the estimate it returns uses that
  newest sample (holding ``f[k-1]`` would add a tick of delay). Euler's chattering of ``z1`` is
  of order ``alpha h``; ``sign(0) = 0``. Within the tick the steps run on ``e = z0 - f`` and
  ``h z1`` (the same Euler steps, fewer operations).
* At the first sample ``z0 = f[0]``, ``z1 = 0`` and the output is 0.

Limitation of the hold: ``z1`` is read at the end of each tick, after the held angle has jumped
by a tick's motion at its start, which is where the chattering cycle is at its low point: on a
ramp the estimate sits a near-constant 0.8 rad/s (of order ``alpha T / 2``) below the speed at
the default ``C``, and at 0.2 rev/s its rms error (0.74 rad/s) exceeds the finite
difference's (0.59 rad/s). The error scales as ``sqrt(C eps)`` and beats the finite
difference's ``delta / T`` only for ``C`` of order ``delta / T^2 = 1534 rad/s^2`` or less
(``C = 500 rad/s^2``: 0.27 rad/s rms on that ramp).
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
    accel_bound_rad_s2:
        Bound C on the shaft's acceleration in rad/s^2 (> 0).
    substeps:
        Euler steps per tick (integer >= 1).
    """

    accel_bound_rad_s2: float = 2000.0
    substeps: int = 10

    def __post_init__(self) -> None:
        checks.positive("accel_bound_rad_s2", self.accel_bound_rad_s2)
        checks.integer_at_least("substeps", self.substeps, 1)


class Levant(Estimator):
    """``z1`` of Levant's differentiator driven by the encoder angle held over each tick."""

    name = "levant"
    Params = LevantParams

    def __init__(self, setup: EstimatorSetup, params: LevantParams | None = None) -> None:
        super().__init__(setup)
        self.params = params or LevantParams()
        p = self.params
        c = p.accel_bound_rad_s2
        h = setup.dt_s / p.substeps
        self._scale = setup.rad_per_count
        self._h = h
        # per Euler step, on the scaled speed v = h z1: lambda h and alpha h^2, with
        # lambda = 1.5 sqrt(C), alpha = 1.1 C
        self._lam_h = 1.5 * math.sqrt(c) * h
        self._alpha_h2 = 1.1 * c * h * h
        self._steps = range(p.substeps)
        self.reset()

    def reset(self) -> None:
        self._z0 = 0.0
        self._v = 0.0  # h z1
        self._started = False

    def update(self, sample: Sample) -> float:
        f = self._scale * sample.counts
        if not self._started:
            self._z0 = f
            self._v = 0.0
            self._started = True
            return 0.0
        # f is held over the tick, so e = z0 - f moves as z0 does: e' = z0' = u
        e = self._z0 - f
        v = self._v
        lam_h = self._lam_h
        alpha_h2 = self._alpha_h2
        sqrt = math.sqrt
        for _ in self._steps:
            # z0 += h (z1 - lambda |e|^(1/2) sign e);  z1 += -h alpha sign e
            if e > 0.0:
                e += v - lam_h * sqrt(e)
                v -= alpha_h2
            elif e < 0.0:
                e += v + lam_h * sqrt(-e)
                v += alpha_h2
            else:
                e += v
        self._z0 = f + e
        self._v = v
        return v / self._h
