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
  of order ``alpha h``; ``sign(0) = 0``.
* At the first sample ``z0 = f[0]``, ``z1 = 0`` and the output is 0.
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
        # per Euler step: lambda h and alpha h, with lambda = 1.5 sqrt(C), alpha = 1.1 C
        self._lam_h = 1.5 * math.sqrt(c) * h
        self._alpha_h = 1.1 * c * h
        self._steps = range(p.substeps)
        self.reset()

    def reset(self) -> None:
        self._z0 = 0.0
        self._z1 = 0.0
        self._started = False

    def update(self, sample: Sample) -> float:
        f = self._scale * sample.counts
        if not self._started:
            self._z0 = f
            self._z1 = 0.0
            self._started = True
            return 0.0
        z0 = self._z0
        z1 = self._z1
        h = self._h
        lam_h = self._lam_h
        alpha_h = self._alpha_h
        sqrt = math.sqrt
        for _ in self._steps:
            e = z0 - f
            # z0 += h (z1 - lambda |e|^(1/2) sign e);  z1 += -h alpha sign e
            if e > 0.0:
                z0 += h * z1 - lam_h * sqrt(e)
                z1 -= alpha_h
            elif e < 0.0:
                z0 += h * z1 + lam_h * sqrt(-e)
                z1 += alpha_h
            else:
                z0 += h * z1
        self._z0 = z0
        self._z1 = z1
        return z1
