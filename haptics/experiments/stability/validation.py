"""The Z-width criterion against the sampled-data theory: the released handle's largest stable K.

On the ideal device (:func:`haptics.experiments.stability.zwidth.ideal_device`: the theory's ZOH plant, pure torque
drive, no friction or quantisation, RK4), with the encoder difference as the speed, the release
probe's largest stable K is measured through the haptic loop by bisection
(:func:`measure_max_stiffness`) and set against two numbers of the eigenvalues of the sampled
closed loop (:mod:`haptics.experiments.stability.theory`):

* the **bound**: the largest K whose eigenvalues are inside the unit circle;
* the **criterion's K**: the largest K whose slowest mode decays faster than the criterion's
  ``min_growth_per_s`` (-0.5/s): what the criterion, which calls an oscillation above the level
  that decays slower than that sustained, should find. It is 0.1 to 2.6 % below the bound in
  the cases here.

:data:`CASES` are the default sixteen: ``B = -b/2, 0, b, 3b`` at two physical dampings ``b``
and two loop rates, on the bare knob (no fingertip left on it); :func:`validation_cases` makes others.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from estimation import checks
from estimation.errors import ConfigError
from haptics.device.config import DeviceConfig, tick_of_rate
from haptics.device.mechanism import MAX_HANDLE_FRICTION
from haptics.experiments.progress import Progress, progress_of
from haptics.experiments.stability.theory import max_stable_stiffness, max_stiffness_at_rate
from haptics.experiments.stability.zwidth import (
    MeasuredBound,
    ProbeParams,
    bisect_stiffness,
    classify,
    ideal_device,
    run_probe,
)
from haptics.experiments.sweep import run_tasks

__all__ = ["CASES", "VALIDATION_PROBE", "ValidationCase", "ValidationRow", "ideal_boundary",
           "measure_max_stiffness", "release_plant", "run_validation", "validation_cases", "validation_json",
           "validation_table"]


@dataclass(frozen=True, kw_only=True)
class ValidationCase:
    """One case: the ideal device's physical damping ``b``, the wall's ``B`` and the loop rate."""

    physical_damping_Nms_rad: float
    damping_Nms_rad: float
    rate_Hz: float

    def __post_init__(self) -> None:
        # a handle's damping and a tick the simulation takes, as every device's
        checks.positive("physical_damping_Nms_rad", self.physical_damping_Nms_rad)
        checks.between("physical_damping_Nms_rad", self.physical_damping_Nms_rad, 0.0, MAX_HANDLE_FRICTION,
                       "a handle's viscous damping, N m s/rad")
        tick_of_rate("rate_Hz", self.rate_Hz)
        checks.between("damping_Nms_rad", self.damping_Nms_rad, -MAX_HANDLE_FRICTION, MAX_HANDLE_FRICTION,
                       "a wall's damping, N m s/rad")
        if not self.damping_Nms_rad > -self.physical_damping_Nms_rad:
            raise ConfigError("damping_Nms_rad", self.damping_Nms_rad,
                              f"B > -b = {-self.physical_damping_Nms_rad:g} N m s/rad (at B <= -b no K is stable)")


def validation_cases(rates_Hz: tuple[float, ...] = (1000.0, 2000.0),
                     physical_damping_Nms_rad: tuple[float, ...] = (1e-4, 4e-4),
                     damping_ratios: tuple[float, ...] = (-0.5, 0.0, 1.0, 3.0)) -> tuple[ValidationCase, ...]:
    """Every combination of a loop rate (Hz), a physical damping ``b`` (N m s/rad) and a wall damping
    ``B = r b`` for each ratio ``r`` (> -1), in that order; the defaults are :data:`CASES`.

    Raises
    ------
    ConfigError
        For a rate outside the ticks a device takes (1 Hz to 100 kHz), a damping that is not > 0 or
        past a handle's (:data:`~haptics.device.mechanism.MAX_HANDLE_FRICTION`, as B), or a ratio
        that is not > -1.
    """
    for r in damping_ratios:
        checks.finite("damping_ratio", r)
        if not r > -1.0:
            raise ConfigError("damping_ratio", r, "B/b > -1 (at B <= -b no K is stable)")
    return tuple(ValidationCase(physical_damping_Nms_rad=b, damping_Nms_rad=r * b, rate_Hz=f)
                 for f in rates_Hz for b in physical_damping_Nms_rad for r in damping_ratios)


#: B = -b/2, 0, b, 3b; b = 0.1 and 0.4 mN m s/rad; 1 and 2 kHz.
CASES = validation_cases()

#: The probe of the validation: the bare knob, 0.6 s.
VALIDATION_PROBE = ProbeParams(duration_s=0.6, release_inertia_kgm2=0.0)


def release_plant(config: DeviceConfig, extra_inertia_kgm2: float) -> tuple[float, float]:
    """Inertia (kg m^2) and viscous damping (N m s/rad) at the handle of the release probe's
    device: handle, rotor and motor damping through the ratio squared, plus ``extra_inertia_kgm2``."""
    m, mech = config.motor, config.mechanism
    n2 = mech.transmission_ratio**2
    inertia = mech.handle_inertia_kgm2 + n2 * m.rotor_inertia_kgm2 + extra_inertia_kgm2
    return inertia, mech.handle_viscous_friction_Nms + n2 * m.viscous_friction_Nms


def ideal_boundary(config: DeviceConfig, damping_Nms_rad: NDArray[np.float64],
                   extra_inertia_kgm2: float) -> NDArray[np.float64]:
    """The sampled-data bound (N m/rad) per B of the release probe's device (:func:`release_plant`)
    with ideal sensors and no Coulomb friction."""
    inertia, b = release_plant(config, extra_inertia_kgm2)
    return np.array([max_stable_stiffness(float(B), inertia_kgm2=inertia, physical_damping_Nms_rad=b,
                                          period_s=config.simulation.tick_s, rtol=1e-6) for B in damping_Nms_rad])


def measure_max_stiffness(damping_Nms_rad: float, config: DeviceConfig, *, k_start_Nm_rad: float,
                          probe: ProbeParams = VALIDATION_PROBE, source: str = "encoder", rtol: float = 1e-3,
                          seed: int = 0) -> MeasuredBound:
    """The release probe's largest stable K on ``config``, by bisection through the haptic loop
    (:func:`haptics.experiments.stability.zwidth.bisect_stiffness`, down to 1e-6 of the start)."""
    rad_per_count = 2.0 * math.pi / config.encoder.counts_per_rev / config.mechanism.transmission_ratio

    def is_stable(k: float) -> tuple[bool, float]:
        r = run_probe("release", source=source, stiffness_Nm_rad=k, damping_Nms_rad=damping_Nms_rad, config=config,
                      probe=probe, passivity=False, seed=seed)
        v = classify(r, probe, "release", rad_per_count)
        return v.stable, v.growth_per_s

    return bisect_stiffness(is_stable, k_start_Nm_rad=k_start_Nm_rad, rtol=rtol,
                            k_floor_Nm_rad=1e-6 * k_start_Nm_rad)


@dataclass(frozen=True)
class ValidationRow:
    """One case's measured K_max against the eigenvalues' (N m/rad)."""

    case: ValidationCase
    measured: MeasuredBound
    bound_Nm_rad: float
    criterion_Nm_rad: float

    @property
    def measured_over_bound(self) -> float:
        """Measured K_max over the eigenvalue bound."""
        return self.measured.stable_Nm_rad / self.bound_Nm_rad

    @property
    def measured_over_criterion(self) -> float:
        """Measured K_max over the criterion's K of the eigenvalues."""
        return self.measured.stable_Nm_rad / self.criterion_Nm_rad


def _validate(task: tuple[ValidationCase, float, DeviceConfig | None]) -> ValidationRow:
    case, rtol, base = task
    T = 1.0 / case.rate_Hz
    config = ideal_device(case.physical_damping_Nms_rad, T, base)
    inertia, b = release_plant(config, VALIDATION_PROBE.release_inertia_kgm2)
    args = {"inertia_kgm2": inertia, "physical_damping_Nms_rad": b, "period_s": T}
    bound = max_stable_stiffness(case.damping_Nms_rad, **args)
    criterion = max_stiffness_at_rate(case.damping_Nms_rad, VALIDATION_PROBE.min_growth_per_s, **args)
    # start at Gil's 2 (b + B) / T, the heavy-mass approximation (within a factor of 2.3 here); the
    # bisection brackets the boundary from any start
    start = 2.0 * (b + case.damping_Nms_rad) / T
    measured = measure_max_stiffness(case.damping_Nms_rad, config, k_start_Nm_rad=start, rtol=rtol)
    return ValidationRow(case=case, measured=measured, bound_Nm_rad=bound, criterion_Nm_rad=criterion)


def run_validation(cases: tuple[ValidationCase, ...] = CASES, *, base: DeviceConfig | None = None, rtol: float = 1e-3,
                   workers: int | None = None, scheduler: str | None = None,
                   progress: bool | Progress = False) -> list[ValidationRow]:
    """Measure every case (one task each, on a local pool by default, or on a Dask ``scheduler``:
    :func:`haptics.experiments.sweep.run_tasks`) on the ideal device made from ``base``
    (:func:`haptics.experiments.stability.zwidth.ideal_device`; default: the default device).

    ``progress``: ``True`` for the bar of :class:`~haptics.experiments.progress.Progress` on stderr, or any
    object with a ``step()`` method (the command line's bar), stepped once per case as it completes."""
    checks.positive("rtol", rtol)
    with progress_of(progress, "validate", len(cases), "case") as bar:
        return run_tasks(_validate, [(c, rtol, base) for c in cases], workers=workers, scheduler=scheduler,
                         progress=bar)


def validation_table(rows: list[ValidationRow]) -> str:
    """The rows as text: case, measured K_max, the eigenvalues' bound and criterion's K, ratios."""
    header = ["rate Hz", "b mNms/rad", "B/b", "measured K", "bound K", "criterion K", "meas/bound",
              "meas/crit", "sigma 1/s", "runs"]
    lines = [[f"{r.case.rate_Hz:.0f}", f"{1e3 * r.case.physical_damping_Nms_rad:.1f}",
              f"{r.case.damping_Nms_rad / r.case.physical_damping_Nms_rad:+.1f}", f"{r.measured.stable_Nm_rad:.4f}",
              f"{r.bound_Nm_rad:.4f}", f"{r.criterion_Nm_rad:.4f}", f"{r.measured_over_bound:.4f}",
              f"{r.measured_over_criterion:.4f}", f"{r.measured.growth_at_stable_per_s:.2f}", str(r.measured.runs)]
             for r in rows]
    widths = [max(len(x[c]) for x in [header, *lines]) for c in range(len(header))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(x, widths, strict=True)) for x in [header, *lines])


def validation_json(rows: list[ValidationRow]) -> list[dict[str, Any]]:
    """The rows as JSON-ready dictionaries."""
    return [{"rate_Hz": r.case.rate_Hz, "physical_damping_Nms_rad": r.case.physical_damping_Nms_rad,
             "damping_Nms_rad": r.case.damping_Nms_rad, "measured_Nm_rad": r.measured.stable_Nm_rad,
             "measured_unstable_Nm_rad": r.measured.unstable_Nm_rad, "bound_Nm_rad": r.bound_Nm_rad,
             "criterion_Nm_rad": r.criterion_Nm_rad, "measured_over_bound": r.measured_over_bound,
             "measured_over_criterion": r.measured_over_criterion,
             "growth_at_measured_per_s": r.measured.growth_at_stable_per_s, "runs": r.measured.runs} for r in rows]
