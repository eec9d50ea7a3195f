"""Cost of a planar loop tick as a ratio to MuJoCo stepping the same pantograph plus pymunk
stepping the same world.

What it measures
----------------
Whole ``PlanarLoop.run(duration)`` calls of the ``planar-wall``, ``planar-puck`` and
``planar-maze`` scenarios (``haptics.scenarios.scenario(name).loop(params)``), per tick,
lockstep, for two settings: ``LoopParams(shadows=())`` (the source estimator ``current`` on
both axes only; the goal's row) and ``LoopParams()`` (every other registered estimator a shadow
on both axes, for where the time goes).

The floor is the same plant and the same world doing the same motion, without the loop: once
per row, before the timed trials, one run records ``dev.data.ctrl`` after every write
(``record_ctrl`` of ``bench_loop.py``) and the proxy's force before every pymunk step; the
floor is then a fresh ``MjData`` replaying the ctrl vectors (``mj_step(nstep=substeps)`` per
tick) plus a fresh copy of the world, rebuilt by ``world.reset`` at the home position,
replaying the proxy forces (``proxy.force = f; space.step(h)``, ``substeps`` per tick). The
MuJoCo replay's end state is checked against the recorded run's.

How
---
As the other benchmarks: loop and floor blocks interleaved, the garbage collector off inside
the floor's timed block (the loop turns it off itself), per-trial ratios against the
neighbouring floor block, medians over trials, one warm-up round not reported. Goal: at most
1.5x.

Run
---
::

    .venv/bin/python benchmarks/bench_planar.py            # about 40 s
    .venv/bin/python benchmarks/bench_planar.py --json --trials 5 --duration 2
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from typing import Any

import mujoco
import numpy as np
from _common import environment, format_table, gc_paused, iqr
from bench_loop import record_ctrl, time_floor

from haptics.loop import LoopParams
from haptics.planar.loop import PlanarLoop
from haptics.scenarios import scenario

#: A planar loop tick may cost at most this many floor ticks.
GOAL_RATIO = 1.5
SCENES = ("planar-wall", "planar-puck", "planar-maze")


def record_forces(loop: PlanarLoop) -> list[tuple[float, float]]:
    """Wrap the coupling's reset so each new space records the proxy's force before every step."""
    coupling = loop.renderer
    forces: list[tuple[float, float]] = []
    reset = coupling.reset

    def recording_reset(x: float, y: float) -> None:
        reset(x, y)
        space, proxy = coupling.world.space, coupling.world.proxy
        step = space.step

        def recorded_step(h: float) -> None:
            forces.append(tuple(proxy.force))
            step(h)

        space.step = recorded_step

    coupling.reset = recording_reset
    return forces


def time_world(loop: PlanarLoop, forces: list[tuple[float, float]]) -> int:
    """ns for a fresh copy of the loop's world replaying ``forces``, ``substeps`` steps a tick."""
    world = type(loop.renderer.world).__new__(type(loop.renderer.world))
    world.__dict__.update({k: v for k, v in loop.renderer.world.__dict__.items()
                           if k not in ("space", "proxy", "objects", "touching")})
    dp = loop.device.params
    world.reset(dp.home_x_m, dp.home_y_m)
    proxy, step = world.proxy, world.space.step
    h = loop.dt_s / loop.substeps
    with gc_paused():
        t0 = time.perf_counter_ns()
        for f in forces:
            proxy.force = f
            step(h)
        t1 = time.perf_counter_ns()
    return t1 - t0


def row(name: str, params: LoopParams, duration: float, trials: int, seed: int) -> dict[str, Any]:
    loop = scenario(name).loop(params, seed=seed)
    dev = loop.device
    forces = record_forces(loop)
    result, ctrl = record_ctrl(dev, lambda: loop.run(duration))
    end = np.concatenate([dev.data.qpos, dev.data.qvel, dev.data.act])
    coupling = loop.renderer
    del coupling.reset  # back to the class's method: the timed runs record nothing
    nstep = dev.params.motors.simulation.substeps
    _, d2 = time_floor(dev.model, ctrl, nstep)
    matches = bool(np.array_equal(end, np.concatenate([d2.qpos, d2.qvel, d2.act])))
    ticks = result.ticks
    us, floor, ratio, in_tick = [], [], [], []
    for trial in range(trials + 1):
        t0 = time.perf_counter_ns()
        r = loop.run(duration)
        t1 = time.perf_counter_ns()
        f_ns = time_floor(dev.model, ctrl, nstep)[0] + time_world(loop, forces)
        if trial == 0:
            continue  # warm-up
        us.append((t1 - t0) / 1e3 / r.ticks)
        floor.append(f_ns / 1e3 / ticks)
        ratio.append(us[-1] / floor[-1])
        in_tick.append(r.timing["execution_us"]["mean"])
    return {"scene": name, "shadows": "none" if params.shadows == () else "all",
            "us_per_tick": statistics.median(us), "in_tick_us": statistics.median(in_tick),
            "floor_us_per_tick": statistics.median(floor), "ratio": statistics.median(ratio),
            "ratio_iqr": iqr(ratio) if len(ratio) > 1 else [ratio[0], ratio[0]], "floor_matches": matches}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--duration", type=float, default=2.0, help="seconds per run (default 2)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rows = [row(name, params, args.duration, args.trials, args.seed)
            for name in SCENES for params in (LoopParams(shadows=()), LoopParams())]
    if args.json:
        print(json.dumps({"environment": environment(), "goal_ratio": GOAL_RATIO, "rows": rows}))
        return
    print(f"planar loop tick against mj_step + pymunk step of the same plant and world "
          f"({args.trials} trials of {args.duration:g} s, medians; mujoco {mujoco.__version__})")
    header = ["scene", "shadows", "us/tick", "us/tick in-tick", "floor us/tick", "ratio", "ratio IQR", "goal"]
    table = [[r["scene"], r["shadows"], f"{r['us_per_tick']:.1f}", f"{r['in_tick_us']:.1f}",
              f"{r['floor_us_per_tick']:.1f}", f"{r['ratio']:.2f}x",
              f"{r['ratio_iqr'][0]:.2f}-{r['ratio_iqr'][1]:.2f}",
              ("met" if r["ratio"] <= GOAL_RATIO else "not met") if r["shadows"] == "none" else "-"]
             for r in rows]
    print(format_table(header, table))
    if not all(r["floor_matches"] for r in rows):
        print("warning: a MuJoCo replay did not end where its recorded run did")


if __name__ == "__main__":
    main()
