"""Figures of the planar scenarios: each world's walls and objects, the end effector's path and
the proxy's, seeded runs of ``planar-wall``, ``planar-puck`` and ``planar-maze``."""

from __future__ import annotations

from pathlib import Path

from haptics.loop import LoopParams
from haptics.planar.scenario import PLANAR_SCENARIOS, planar_scenario

__all__ = ["write_figures"]


def write_figures(out: Path, seed: int = 0) -> Path:
    """Draw the three scenarios side by side into ``out/worlds.png``; returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.4))
    for ax, name in zip(axes, PLANAR_SCENARIOS, strict=True):
        sc = planar_scenario(name)
        loop = sc.loop(LoopParams(velocity="encoder", shadows=()), seed=seed)
        result = loop.run(sc.duration_s)
        c = result.columns
        world = loop.renderer.world
        for (x0, y0), (x1, y1), r in world.segments():
            ax.plot([x0 * 1e3, x1 * 1e3], [y0 * 1e3, y1 * 1e3], color="0.3", lw=2 * r * 1e3 * 1.5,
                    solid_capstyle="round")
        ax.plot(c["true_x_m"] * 1e3, c["true_y_m"] * 1e3, color="tab:red", lw=1, label="end effector (true)")
        ax.plot(c["proxy_x_m"] * 1e3, c["proxy_y_m"] * 1e3, color="tab:blue", lw=1, ls="--", label="proxy")
        for i, radius in enumerate(world.object_radii()):
            ox, oy = result.objects[:, 2 * i] * 1e3, result.objects[:, 2 * i + 1] * 1e3
            ax.plot(ox, oy, color="tab:green", lw=1, label="puck centre")
            for k in (0, len(ox) - 1):
                ax.add_patch(plt.Circle((ox[k], oy[k]), radius * 1e3, color="tab:green", alpha=0.25 if k else 0.5))
        ax.set_title(f"{name}: {len(result.contacts.events)} contacts, "
                     f"peak {result.summary()['planar']['peak_force_N']:.2f} N")
        ax.set_aspect("equal")
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / "worlds.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
