"""Z-width maps: a grid of wall stiffness and damping swept for one or more velocity sources.

The grid is ``K`` log-spaced from ``k_low`` to ``k_high`` (N m/rad) and ``B`` linear from
``b_low`` to ``b_high`` (N m s/rad, negative values allowed); every point is
:func:`haptics.experiments.stability.zwidth.run_point` (two probes, classified stable or unstable).

What a map reports, per velocity source (a noisy point, :class:`haptics.experiments.stability.zwidth.Verdict`, is a
stable loop whose handle the sensors' noise moves above the quantisation level: it counts as
stable, and is reported apart):

* the **boundary**: for each B, the largest K of the grid below which every grid K is stable
  (``None`` where even the lowest K is unstable);
* the **area** of its stable region in the plane of ``log10 K`` and ``B``: the stable points,
  each standing for its grid cell of ``dlog10K x dB``, in decades x mN m s/rad; and the part of
  it that is noisy;
* between two sources, the area stable for one and not the other, both ways.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from estimation import estimator_names
from estimation.errors import ConfigError
from haptics.device.config import DeviceConfig
from haptics.experiments.progress import Progress, progress_of
from haptics.experiments.stability.zwidth import PROBES, PointResult, PointTask, ProbeParams, Verdict, run_point
from haptics.experiments.sweep import run_tasks

__all__ = ["B_RANGE", "K_RANGE", "MAX_GRID_POINTS", "Grid", "ZWidthMap", "check_sweep", "grid_tasks", "parse_grid",
           "sweep"]

_GRID_FORM = "K_LOW:K_HIGH:N_K,B_LOW:B_HIGH:N_B (N m/rad, N m s/rad; 0 < K_LOW < K_HIGH, B_LOW < B_HIGH, N >= 2)"
#: The range of a grid's K, N m/rad, and of its B, N m s/rad: any wall a device renders, and torques
#: that stay finite at any angle and speed.
K_RANGE = (1e-6, 1e6)
B_RANGE = (-1e3, 1e3)
#: The most points of a grid (N_K x N_B), for each source: each is two probes of the wall.
MAX_GRID_POINTS = 100_000


@dataclass(frozen=True, kw_only=True)
class Grid:
    """The swept plane: K log-spaced (N m/rad), B linear (N m s/rad), within :data:`K_RANGE` and
    :data:`B_RANGE`, at most :data:`MAX_GRID_POINTS` points."""

    k_low_Nm_rad: float = 0.01
    k_high_Nm_rad: float = 10.0
    n_k: int = 20
    b_low_Nms_rad: float = -0.001
    b_high_Nms_rad: float = 0.0035
    n_b: int = 10

    def __post_init__(self) -> None:
        ok = (0.0 < self.k_low_Nm_rad < self.k_high_Nm_rad and math.isfinite(self.k_high_Nm_rad)
              and math.isfinite(self.b_low_Nms_rad) and math.isfinite(self.b_high_Nms_rad)
              and self.b_low_Nms_rad < self.b_high_Nms_rad
              and all(isinstance(n, int) and not isinstance(n, bool) and n >= 2 for n in (self.n_k, self.n_b)))
        if not ok:
            raise ConfigError("grid", self.spec(), _GRID_FORM)
        if not (K_RANGE[0] <= self.k_low_Nm_rad and self.k_high_Nm_rad <= K_RANGE[1]
                and B_RANGE[0] <= self.b_low_Nms_rad and self.b_high_Nms_rad <= B_RANGE[1]):
            raise ConfigError("grid", self.spec(), f"K from {K_RANGE[0]:g} to {K_RANGE[1]:g} N m/rad and B from "
                                                   f"{B_RANGE[0]:g} to {B_RANGE[1]:g} N m s/rad (walls whose torques "
                                                   "stay finite numbers)")
        points = self.n_k * self.n_b
        if points > MAX_GRID_POINTS:
            raise ConfigError("grid", self.spec(), f"at most {MAX_GRID_POINTS} points, N_K x N_B (this one has "
                                                   f"{points:.3g}, each two probes of the wall: {2 * points:.3g} "
                                                   "probes a source)")

    def spec(self) -> str:
        """The grid as the command line writes it."""
        return (f"{self.k_low_Nm_rad:g}:{self.k_high_Nm_rad:g}:{self.n_k},"
                f"{self.b_low_Nms_rad:g}:{self.b_high_Nms_rad:g}:{self.n_b}")

    def stiffness(self) -> NDArray[np.float64]:
        """The K values, N m/rad."""
        return np.geomspace(self.k_low_Nm_rad, self.k_high_Nm_rad, self.n_k)

    def damping(self) -> NDArray[np.float64]:
        """The B values, N m s/rad."""
        return np.linspace(self.b_low_Nms_rad, self.b_high_Nms_rad, self.n_b)

    @property
    def cell_area(self) -> float:
        """Area one point stands for, decades x mN m s/rad."""
        d_log_k = math.log10(self.k_high_Nm_rad / self.k_low_Nm_rad) / (self.n_k - 1)
        return d_log_k * 1e3 * (self.b_high_Nms_rad - self.b_low_Nms_rad) / (self.n_b - 1)


def parse_grid(text: str) -> Grid:
    """A :class:`Grid` from ``K_LOW:K_HIGH:N_K,B_LOW:B_HIGH:N_B``.

    Raises
    ------
    ConfigError
        Naming ``grid``, the text and the expected form.
    """
    try:
        k_part, b_part = text.split(",")
        k_lo, k_hi, n_k = k_part.split(":")
        b_lo, b_hi, n_b = b_part.split(":")
        values = float(k_lo), float(k_hi), int(n_k), float(b_lo), float(b_hi), int(n_b)
    except ValueError:
        raise ConfigError("grid", text, _GRID_FORM) from None
    try:
        return Grid(k_low_Nm_rad=values[0], k_high_Nm_rad=values[1], n_k=values[2], b_low_Nms_rad=values[3],
                    b_high_Nms_rad=values[4], n_b=values[5])
    except ConfigError as error:  # the text as given, and what the grid expected of it
        raise ConfigError("grid", text, error.expected) from None


@dataclass
class ZWidthMap:
    """A swept map: every point's result, in the order (source, K, B)."""

    sources: tuple[str, ...]
    grid: Grid
    passivity: bool
    seed: int
    probe: ProbeParams
    points: list[PointResult]
    elapsed_s: float

    def verdicts(self, source: str, verdict: Verdict) -> NDArray[np.bool_]:
        """Where ``source``'s points have ``verdict``, as an array ``[i_K, i_B]``."""
        out = np.zeros((self.grid.n_k, self.grid.n_b), dtype=bool)
        for p in self.points:
            if p.source == source:
                out[p.index[1], p.index[2]] = p.verdict is verdict
        return out

    def stable(self, source: str) -> NDArray[np.bool_]:
        """Where ``source``'s loop is stable (verdict stable or noisy), ``[i_K, i_B]``."""
        return ~self.verdicts(source, Verdict.UNSTABLE)

    def noisy_area(self, source: str) -> float:
        """The noisy part of the stable area, decades x mN m s/rad."""
        return float(self.verdicts(source, Verdict.NOISY).sum()) * self.grid.cell_area

    def boundary(self, source: str) -> list[float | None]:
        """Per B, the largest grid K below which every grid K is stable (``None``: not even the lowest)."""
        stable, k = self.stable(source), self.grid.stiffness()
        out: list[float | None] = []
        for j in range(self.grid.n_b):
            run = 0
            while run < self.grid.n_k and stable[run, j]:
                run += 1
            out.append(float(k[run - 1]) if run else None)
        return out

    def area(self, source: str) -> float:
        """Stable area, decades x mN m s/rad."""
        return float(self.stable(source).sum()) * self.grid.cell_area

    def area_between(self, a: str, b: str) -> tuple[float, float]:
        """Area stable for ``a`` and not ``b``, and for ``b`` and not ``a`` (decades x mN m s/rad)."""
        sa, sb = self.stable(a), self.stable(b)
        cell = self.grid.cell_area
        return float((sa & ~sb).sum()) * cell, float((sb & ~sa).sum()) * cell

    def to_json(self) -> dict[str, Any]:
        """The JSON summary."""
        pairs = {}
        for i, a in enumerate(self.sources):
            for b in self.sources[i + 1:]:
                only_a, only_b = self.area_between(a, b)
                pairs[f"{a}|{b}"] = {f"{a}_only": round(only_a, 6), f"{b}_only": round(only_b, 6)}
        return {
            "grid": {"spec": self.grid.spec(), "stiffness_Nm_rad": [float(x) for x in self.grid.stiffness()],
                     "damping_Nms_rad": [float(x) for x in self.grid.damping()],
                     "cell_area_decade_mNms_rad": self.grid.cell_area},
            "passivity": "on" if self.passivity else "off",
            "seed": self.seed,
            "points": len(self.points),
            "elapsed_s": round(self.elapsed_s, 3),
            "sources": {s: {"stable_points": int(self.stable(s).sum()),
                            "noisy_points": int(self.verdicts(s, Verdict.NOISY).sum()),
                            "area_decade_mNms_rad": round(self.area(s), 6),
                            "noisy_area_decade_mNms_rad": round(self.noisy_area(s), 6),
                            "boundary_Nm_rad": self.boundary(s)} for s in self.sources},
            "area_between": pairs,
        }

    def rows(self) -> tuple[list[str], list[list[Any]]]:
        """The CSV's header and rows: every point's coordinates, verdict and probes' measurements."""
        probe_cols = [f"{p}_{c}" for p in PROBES for c in ("reason", "amplitude_early_rad", "amplitude_late_rad",
                                                            "growth_per_s", "contacts",
                                                            "amplitude_late_noiseless_rad")]
        header = ["source", "i_K", "i_B", "K_Nm_rad", "B_Nms_rad", "stable", "verdict", "reason", *probe_cols]
        rows = []
        for p in self.points:
            row: list[Any] = [p.source, p.index[1], p.index[2], repr(p.stiffness_Nm_rad), repr(p.damping_Nms_rad),
                              int(p.stable), p.verdict.value, p.reason]
            for v in p.probes:
                noiseless = "" if v.amplitude_late_noiseless_rad is None else repr(v.amplitude_late_noiseless_rad)
                row += [v.reason, repr(v.amplitude_early_rad), repr(v.amplitude_late_rad), repr(v.growth_per_s),
                        v.contacts, noiseless]
            rows.append(row)
        return header, rows

    def write_csv(self, path: Path) -> None:
        """:meth:`rows` as a CSV file."""
        header, rows = self.rows()
        with path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows(rows)

    def table(self) -> str:
        """The boundaries (rows: B) and the areas, as text."""
        header = ["B (mN m s/rad)", *(f"K_max {s}" for s in self.sources)]
        rows = []
        bounds = [self.boundary(s) for s in self.sources]
        for j, b in enumerate(self.grid.damping()):
            rows.append([f"{1e3 * b:+.3f}", *("-" if bd[j] is None else f"{bd[j]:.4g}" for bd in bounds)])
        widths = [max(len(r[c]) for r in [header, *rows]) for c in range(len(header))]
        lines = ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in [header, *rows]]
        lines.append("stable area (decades x mN m s/rad), of the grid's "
                     f"{self.grid.cell_area * self.grid.n_k * self.grid.n_b:.3f}, and its noisy part:")
        for s in self.sources:
            lines.append(f"  {s:<18} {self.area(s):7.3f}  ({int(self.stable(s).sum())} of "
                         f"{self.grid.n_k * self.grid.n_b} points), noisy {self.noisy_area(s):.3f} "
                         f"({int(self.verdicts(s, Verdict.NOISY).sum())} points)")
        for i, a in enumerate(self.sources):
            for b in self.sources[i + 1:]:
                only_a, only_b = self.area_between(a, b)
                lines.append(f"  between {a} and {b}: {only_a:.3f} stable only with {a}, {only_b:.3f} only with {b}")
        return "\n".join(lines)


def check_sweep(sources: tuple[str, ...], seed: int) -> None:
    """Raise :class:`ConfigError` for a source that is not a registered estimator (``velocity``)
    or a seed that is not an integer >= 0."""
    names = estimator_names()
    for s in sources:
        if s not in names:
            raise ConfigError("velocity", s, f"one of {', '.join(names)}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError("seed", seed, "an integer >= 0")


def grid_tasks(source: str, grid: Grid, config: DeviceConfig, *, i_source: int, probe: ProbeParams,
               passivity: bool, seed: int) -> list[PointTask]:
    """The points of ``grid`` for one source on one device, in the order (K, B), indexed
    ``(i_source, i_K, i_B)`` (the index seeds each point's noise)."""
    return [PointTask(source=source, stiffness_Nm_rad=float(k), damping_Nms_rad=float(b), index=(i_source, ik, ib),
                      seed=seed, config=config, probe=probe, passivity=passivity)
            for ik, k in enumerate(grid.stiffness()) for ib, b in enumerate(grid.damping())]


def sweep(sources: tuple[str, ...], grid: Grid, config: DeviceConfig, *, probe: ProbeParams | None = None,
          passivity: bool = False, seed: int = 0, workers: int | None = None, scheduler: str | None = None,
          progress: bool | Progress = False) -> ZWidthMap:
    """Sweep ``grid`` for every source on ``config`` (see the module docstring).

    ``progress``: ``True`` for the bar of :class:`~haptics.experiments.progress.Progress` on stderr, or any
    object with a ``step()`` method (the command line's bar), stepped once per point as it completes.

    Raises
    ------
    ConfigError
        For an unknown source, a bad seed, worker count or scheduler.
    """
    check_sweep(sources, seed)
    probe = probe or ProbeParams()
    tasks = [t for i, s in enumerate(sources)
             for t in grid_tasks(s, grid, config, i_source=i, probe=probe, passivity=passivity, seed=seed)]
    start = time.perf_counter()
    with progress_of(progress, "zwidth", len(tasks), "point") as bar:
        points = run_tasks(run_point, tasks, workers=workers, scheduler=scheduler, progress=bar)
    return ZWidthMap(sources=tuple(sources), grid=grid, passivity=passivity, seed=seed, probe=probe, points=points,
                     elapsed_s=time.perf_counter() - start)
