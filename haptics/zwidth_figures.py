"""The K-B plane of a Z-width map, one panel per velocity source (PNG, no display needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from haptics.config import DeviceConfig
from haptics.zwidth import Verdict
from haptics.zwidth_map import ZWidthMap
from haptics.zwidth_validation import ideal_boundary

__all__ = ["write_map_figure"]


def write_map_figure(zmap: ZWidthMap, config: DeviceConfig, path: Path, title: str = "") -> None:
    """Stable (o), noisy (^) and unstable (x) points, the boundary and the ideal sampled-data bound,
    per source."""
    n = len(zmap.sources)
    fig = Figure(figsize=(4.2 * n, 4.2), layout="constrained")
    axes = fig.subplots(1, n, sharey=True, squeeze=False)[0]
    k, b = zmap.grid.stiffness(), zmap.grid.damping()
    bb, kk = np.meshgrid(b, k)
    fine = np.linspace(b[0], b[-1], 200)
    bound = ideal_boundary(config, fine, zmap.probe.release_inertia_kgm2)
    for ax, source in zip(axes, zmap.sources, strict=True):
        for verdict, marker, color, label in ((Verdict.STABLE, "o", "tab:green", "stable"),
                                              (Verdict.NOISY, "^", "tab:orange", "stable, noisy (noise-driven)"),
                                              (Verdict.UNSTABLE, "x", "tab:red", "unstable")):
            where = zmap.verdicts(source, verdict)
            ax.scatter(1e3 * bb[where], kk[where], marker=marker, s=18, color=color, label=label)
        edge = zmap.boundary(source)
        ax.step(1e3 * b, [np.nan if e is None else e for e in edge], where="mid", color="black", lw=1.5,
                label="boundary")
        shown = bound > 0
        ax.plot(1e3 * fine[shown], bound[shown], "--", color="tab:blue", lw=1.2, label="ideal sampled-data bound")
        ax.set_yscale("log")
        ax.set_ylim(k[0] / 1.5, k[-1] * 1.5)
        ax.set_xlabel("wall damping B (mN m s/rad)")
        ax.set_title(f"{source}: stable area {zmap.area(source):.2f}, noisy {zmap.noisy_area(source):.2f}", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("wall stiffness K (N m/rad)")
    axes[0].legend(loc="lower right", fontsize=7)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=110)
