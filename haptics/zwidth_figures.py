"""The K-B plane of a Z-width map, one panel per velocity source (PNG, no display needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from haptics.config import DeviceConfig
from haptics.stability_theory import max_stable_stiffness
from haptics.zwidth_map import ZWidthMap

__all__ = ["ideal_boundary", "write_map_figure"]


def ideal_boundary(config: DeviceConfig, damping_Nms_rad: np.ndarray, extra_inertia_kgm2: float) -> np.ndarray:
    """The sampled-data bound (N m/rad) of the release probe's device: the handle with
    ``extra_inertia_kgm2`` on it, its inertia and viscous damping at the handle (the motor's
    through the ratio squared), with ideal sensors and no Coulomb friction."""
    m, mech = config.motor, config.mechanism
    n2 = mech.transmission_ratio**2
    inertia = mech.handle_inertia_kgm2 + n2 * m.rotor_inertia_kgm2 + extra_inertia_kgm2
    b = mech.handle_viscous_friction_Nms + n2 * m.viscous_friction_Nms
    return np.array([max_stable_stiffness(float(B), inertia_kgm2=inertia, physical_damping_Nms_rad=b,
                                          period_s=config.simulation.tick_s, rtol=1e-6) for B in damping_Nms_rad])


def write_map_figure(zmap: ZWidthMap, config: DeviceConfig, path: Path, title: str = "") -> None:
    """Stable (o) and unstable (x) points, the boundary and the ideal sampled-data bound, per source."""
    n = len(zmap.sources)
    fig = Figure(figsize=(4.2 * n, 4.2), layout="constrained")
    axes = fig.subplots(1, n, sharey=True, squeeze=False)[0]
    k, b = zmap.grid.stiffness(), zmap.grid.damping()
    bb, kk = np.meshgrid(b, k)
    fine = np.linspace(b[0], b[-1], 200)
    bound = ideal_boundary(config, fine, zmap.probe.release_inertia_kgm2)
    for ax, source in zip(axes, zmap.sources, strict=True):
        stable = zmap.stable(source)
        ax.scatter(1e3 * bb[stable], kk[stable], marker="o", s=18, color="tab:green", label="stable")
        ax.scatter(1e3 * bb[~stable], kk[~stable], marker="x", s=18, color="tab:red", label="unstable")
        edge = zmap.boundary(source)
        ax.step(1e3 * b, [np.nan if e is None else e for e in edge], where="mid", color="black", lw=1.5,
                label="boundary")
        shown = bound > 0
        ax.plot(1e3 * fine[shown], bound[shown], "--", color="tab:blue", lw=1.2, label="ideal sampled-data bound")
        ax.set_yscale("log")
        ax.set_ylim(k[0] / 1.5, k[-1] * 1.5)
        ax.set_xlabel("wall damping B (mN m s/rad)")
        ax.set_title(f"{source}: area {zmap.area(source):.2f}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("wall stiffness K (N m/rad)")
    axes[0].legend(loc="lower right", fontsize=7)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=110)
