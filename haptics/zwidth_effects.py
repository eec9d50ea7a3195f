"""What moves the Z-width boundary: a device's effects added one at a time, then its velocity sources.

From the ideal device of the sampled-data theory (:func:`haptics.zwidth.idealise` of the given
device: pure torque drive, no Coulomb friction, ideal sensors, RK4), with the encoder
difference as the speed, the device's own effects come back one at a time, each step keeping
the ones before it:

1. encoder quantisation (the device's counts per revolution);
2. Coulomb friction (motor and handle);
3. the motor's inductance: the current drive's torque lags its command by ``L / R``;
4. the current and voltage sensors' noise, bandwidth and ADCs (the encoder difference reads
   neither, so this step changes nothing for it: a check);
5. MuJoCo's default first-order integrator instead of RK4: the device itself.

Then, on the device itself, the velocity source is swapped (default: ``current``, ``fused``,
``kalman-ca``, ``foaw``, ``levant``). Every step is a Z-width map of the same grid
(:func:`haptics.zwidth_map.grid_tasks`), its points seeded by ``(seed, i_step, i_K, i_B,
i_probe)``; all the steps' points run as one batch (:func:`haptics.sweep.run_tasks`).
"""

from __future__ import annotations

import csv
import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from haptics.config import DeviceConfig
from haptics.sweep import Progress, run_tasks
from haptics.zwidth import ProbeParams, idealise, run_point
from haptics.zwidth_map import Grid, ZWidthMap, check_sweep, grid_tasks

__all__ = ["DEFAULT_SOURCES", "EFFECTS_GRID", "EffectStep", "EffectsResult", "effect_steps", "run_effects"]

#: The sources swapped in on the device itself after the effects.
DEFAULT_SOURCES = ("current", "fused", "kalman-ca", "foaw", "levant")

#: A coarser grid than a map's default (a third of a decade in K, 0.5 mN m s/rad in B from 0: every
#: source's region needs B > 0 on a device with almost no damping of its own).
EFFECTS_GRID = Grid(k_low_Nm_rad=0.01, k_high_Nm_rad=10.0, n_k=10, b_low_Nms_rad=0.0, b_high_Nms_rad=0.0035, n_b=8)


@dataclass(frozen=True, kw_only=True)
class EffectStep:
    """One step: what it adds (``label``), the velocity source and the device."""

    label: str
    source: str
    config: DeviceConfig


def effect_steps(base: DeviceConfig, sources: tuple[str, ...] = DEFAULT_SOURCES) -> tuple[EffectStep, ...]:
    """The steps of the module docstring for the device ``base``; the last effect step's device is ``base``."""
    ideal = idealise(base)
    quantised = dataclasses.replace(ideal, encoder=base.encoder)
    friction = dataclasses.replace(
        quantised, motor=dataclasses.replace(quantised.motor, coulomb_friction_Nm=base.motor.coulomb_friction_Nm),
        mechanism=base.mechanism)
    inductance = dataclasses.replace(friction, motor=base.motor)
    sensors = dataclasses.replace(inductance, current_sensor=base.current_sensor, voltage_sensor=base.voltage_sensor)
    device = dataclasses.replace(sensors, simulation=base.simulation)
    coulomb_mNm = 1e3 * (base.motor.coulomb_friction_Nm * base.mechanism.transmission_ratio
                         + base.mechanism.handle_coulomb_friction_Nm)
    chain = (
        ("ideal: torque drive, no friction, ideal sensors, RK4", ideal),
        (f"+ encoder quantisation ({base.encoder.counts_per_rev} counts/rev)", quantised),
        (f"+ Coulomb friction ({coulomb_mNm:g} mN m at the handle)", friction),
        (f"+ inductance ({1e3 * base.motor.inductance_H:g} mH: the torque lags)", inductance),
        ("+ current and voltage sensors' noise and ADCs", sensors),
        ("+ default integrator: the device itself", device),
    )
    steps = [EffectStep(label=label, source="encoder", config=cfg) for label, cfg in chain]
    steps += [EffectStep(label=f"{s}, on the device itself", source=s, config=device) for s in sources]
    return tuple(steps)


@dataclass
class EffectsResult:
    """Every step's map (one source each), in the steps' order."""

    steps: tuple[EffectStep, ...]
    maps: list[ZWidthMap]
    grid: Grid
    elapsed_s: float

    def table(self) -> str:
        """Per step: the source, stable area and its noisy part, and the boundary at every grid B."""
        damping = self.grid.damping()
        header = ["step", "source", "area", "noisy", *(f"B={1e3 * b:g}" for b in damping)]
        rows = []
        for step, zmap in zip(self.steps, self.maps, strict=True):
            edge = zmap.boundary(step.source)
            rows.append([step.label, step.source, f"{zmap.area(step.source):.3f}",
                         f"{zmap.noisy_area(step.source):.3f}", *("-" if e is None else f"{e:.3g}" for e in edge)])
        widths = [max(len(r[c]) for r in [header, *rows]) for c in range(len(header))]
        lines = ["  ".join(c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True)))
                 for r in [header, *rows]]
        total = self.grid.cell_area * self.grid.n_k * self.grid.n_b
        lines.append(f"areas in decades x mN m s/rad, of the grid's {total:.3f}; B in mN m s/rad; K_max (N m/rad) "
                     "per B: the largest grid K below which every grid K is stable")
        return "\n".join(lines)

    def to_json(self) -> dict[str, Any]:
        """The JSON summary: the grid and, per step, its map's source summary."""
        out = []
        for step, zmap in zip(self.steps, self.maps, strict=True):
            out.append({"label": step.label, **zmap.to_json()["sources"][step.source], "source": step.source})
        first = self.maps[0].to_json()
        return {"grid": first["grid"], "passivity": first["passivity"], "seed": first["seed"],
                "points": sum(len(m.points) for m in self.maps), "elapsed_s": round(self.elapsed_s, 3), "steps": out}

    def write_csv(self, path: Path) -> None:
        """Every point of every step: the step's index and label, then the map's columns."""
        with path.open("w", newline="") as f:
            w = csv.writer(f)
            for i, (step, zmap) in enumerate(zip(self.steps, self.maps, strict=True)):
                header, rows = zmap.rows()
                if i == 0:
                    w.writerow(["i_step", "step", *header])
                w.writerows([i, step.label, *row] for row in rows)


def run_effects(base: DeviceConfig, *, sources: tuple[str, ...] = DEFAULT_SOURCES, grid: Grid = EFFECTS_GRID,
                probe: ProbeParams | None = None, passivity: bool = False, seed: int = 0, workers: int | None = None,
                scheduler: str | None = None, progress: bool = False) -> EffectsResult:
    """Sweep ``grid`` for every step of :func:`effect_steps` (see the module docstring).

    Raises
    ------
    ConfigError
        For an unknown source, a bad seed, worker count or scheduler.
    """
    check_sweep(sources, seed)
    probe = probe or ProbeParams()
    steps = effect_steps(base, sources)
    tasks = [t for i, step in enumerate(steps)
             for t in grid_tasks(step.source, grid, step.config, i_source=i, probe=probe, passivity=passivity,
                                 seed=seed)]
    bar = Progress(len(tasks), "effects") if progress else None
    start = time.perf_counter()
    points = run_tasks(run_point, tasks, workers=workers, scheduler=scheduler, progress=bar)
    elapsed = time.perf_counter() - start
    n = grid.n_k * grid.n_b
    maps = [ZWidthMap(sources=(step.source,), grid=grid, passivity=passivity, seed=seed, probe=probe,
                      points=points[i * n:(i + 1) * n], elapsed_s=elapsed) for i, step in enumerate(steps)]
    return EffectsResult(steps=steps, maps=maps, grid=grid, elapsed_s=elapsed)
