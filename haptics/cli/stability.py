"""Subcommands of ``haptics`` (see :mod:`haptics.cli.main`): ``zwidth`` and ``energy``."""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from estimation import checks
from estimation.errors import ConfigError
from haptics.cli.args import add_device_options, device_config, out_dir, report, written
from haptics.device.mechanism import MAX_HANDLE_FRICTION
from haptics.experiments.progress import Progress, progress
from haptics.experiments.sweep import check_scheduler

if TYPE_CHECKING:
    from haptics.device.config import DeviceConfig
    from haptics.experiments.stability.energy import EnergyExperiment, EnergyResult
    from haptics.experiments.stability.zwidth import ProbeParams

__all__ = ["add_parsers"]


def _where(args: argparse.Namespace) -> str:
    """Where a sweep's points run, in words: the scheduler, or the local workers."""
    if args.scheduler:
        return args.scheduler
    return "1 local worker" if args.workers == 1 else f"{args.workers or 'all'} local workers"


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``zwidth`` and ``energy`` on ``sub``."""
    from estimation import estimator_names
    from haptics.experiments.stability.effects import DEFAULT_SOURCES
    from haptics.experiments.stability.zwidth_map import Grid

    names = estimator_names()
    z = sub.add_parser("zwidth", help="sweep wall stiffness and damping: which does each velocity source render stably")
    mode = z.add_mutually_exclusive_group()
    mode.add_argument("--effects", action="store_true",
                      help="from the ideal device, add the device's effects one at a time (encoder difference), "
                           "then swap the velocity source; each step's boundary K_max(B) by bisection, against "
                           "Abbott and Okamura's passivity condition, and the limit cycles past it: effects.png, "
                           "limit_cycles.png, effects.csv, effects.json")
    mode.add_argument("--validate", action="store_true",
                      help="measure the released handle's largest stable K on the ideal device by bisection in the "
                           "cases of the validation (every --rate, --physical-damping and --damping-ratio), against "
                           "the eigenvalue bound: validation.json")
    z.add_argument("--velocity", nargs="+", choices=names, metavar="NAME",
                   help=f"velocity sources (default: encoder current; with --effects the sources swapped in: "
                        f"{' '.join(DEFAULT_SOURCES)})")
    z.add_argument("--passivity", choices=("on", "off"), help="passivity controller (default: off)")
    z.add_argument("--grid",
                   help="K_LOW:K_HIGH:N_K,B_LOW:B_HIGH:N_B, K log-spaced (N m/rad), B linear (N m s/rad) "
                        f"(default: {Grid().spec()}; not with --effects)")
    z.add_argument("--duration", type=float, help="seconds of each probe (default: 1)")
    add_device_options(z, "the wall scene's device")
    z.add_argument("--ideal", type=float, metavar="B_PHYS",
                   help="the ideal device of the sampled-data theory with this physical damping, N m s/rad")
    z.add_argument("--seed", type=int, help="seed of the sweep (default: 0)")
    z.add_argument("--rate", type=float, nargs="+", metavar="HZ",
                   help="with --validate: the loop rates, Hz (default: 1000 2000)")
    z.add_argument("--physical-damping", type=float, nargs="+", metavar="B_PHYS",
                   help="with --validate: the ideal device's physical dampings b, N m s/rad (default: 1e-4 4e-4)")
    z.add_argument("--damping-ratio", type=float, nargs="+", metavar="R",
                   help="with --validate: the wall dampings B as multiples of b, each > -1 (default: -0.5 0 1 3)")
    z.add_argument("--workers", type=int, help="local processes (default: one per core)")
    z.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run the points on this Dask scheduler")
    z.add_argument("--out", type=Path, default=Path("zwidth"),
                   help="directory for map.png, points.csv and summary.json (effects.*, validation.json) "
                        "(default: %(default)s)")
    z.add_argument("--json", action="store_true", help="print the JSON summary instead of the table")
    z.set_defaults(handler=_zwidth)

    e = sub.add_parser("energy", help="passivity controller on and off: observed against true energy per source")
    e.add_argument("--velocity", nargs="+", choices=names, default=["encoder", "current", "fused"], metavar="NAME",
                   help="velocity sources (default: encoder current fused)")
    e.add_argument("--stiffness", type=float, default=2.0, help="wall K, N m/rad (default: %(default)s)")
    e.add_argument("--damping", type=float, default=0.002, help="wall B, N m s/rad (default: %(default)s)")
    e.add_argument("--duration", type=float, default=4.0, help="seconds per run (default: %(default)s)")
    add_device_options(e, "the wall scene's device")
    e.add_argument("--seed", type=int, default=0, help="seed of the sensors' noise (default: %(default)s)")
    e.add_argument("--out", type=Path, default=Path("energy"),
                   help="directory for energy.png and energy.json (default: %(default)s)")
    e.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    e.set_defaults(handler=_energy)


def _zwidth(args: argparse.Namespace) -> int:
    from haptics.experiments.stability.figures import write_map_figure
    from haptics.experiments.stability.zwidth import ProbeParams, ideal_device
    from haptics.experiments.stability.zwidth_map import Grid, parse_grid, sweep
    from haptics.scenarios.catalog import scenario

    if args.validate:
        for name in ("velocity", "grid", "ideal", "passivity", "duration", "seed"):
            if getattr(args, name) is not None:
                raise ConfigError(name, getattr(args, name), f"no --{name} with --validate (it runs the released "
                                  "bare knob on the ideal device, encoder difference, passivity controller off)")
        return _validate(args)
    for name in ("rate", "physical_damping", "damping_ratio"):
        if getattr(args, name) is not None:
            raise ConfigError(name, getattr(args, name), f"--{name.replace('_', '-')} only with --validate")
    args.passivity, args.seed = args.passivity or "off", 0 if args.seed is None else args.seed
    args.duration = 1.0 if args.duration is None else args.duration
    if args.effects and args.ideal is not None:
        raise ConfigError("ideal", args.ideal, "no --ideal with --effects (it starts from the device's ideal)")
    if args.effects and args.grid is not None:
        raise ConfigError("grid", args.grid, "no --grid with --effects (it bisects K at fixed B)")
    grid = parse_grid(args.grid) if args.grid is not None else None
    probe = ProbeParams(duration_s=checks.positive("duration", args.duration))
    if args.ideal is not None and _own_device(args):
        raise ConfigError("ideal", args.ideal, "either --ideal or a device (--preset, --config, --believe), not both")
    base = scenario("wall").device
    if args.ideal is not None:
        checks.between("ideal", args.ideal, 0.0, MAX_HANDLE_FRICTION, "a physical damping, N m s/rad")
        config = ideal_device(args.ideal, base.simulation.tick_s)
        device = f"the ideal device (b = {args.ideal:g} N m s/rad)"
    elif _own_device(args):
        config, device = device_config(args, base), _described(args)
    else:
        config, device = base, "the wall scene's device"
    check_scheduler(args.scheduler)
    out_dir(args.out)
    if args.effects:
        return _effects(args, config, device, probe)
    grid = grid or Grid()
    sources = tuple(dict.fromkeys(args.velocity or ["encoder", "current"]))
    n = len(sources) * grid.n_k * grid.n_b
    where = _where(args)
    if not args.json:
        print(f"zwidth: {len(sources)} sources x {grid.n_k} K x {grid.n_b} B = {n} points, passivity "
              f"{args.passivity}, {device}, {args.duration:g} s probes, on {where}", flush=True)
    with progress("zwidth", n, "point") as bar:
        zmap = sweep(sources, grid, config, probe=probe, passivity=args.passivity == "on", seed=args.seed,
                     workers=args.workers, scheduler=args.scheduler, progress=bar)
    lost = written(args.out, lambda: write_map_figure(
        zmap, config, args.out / "map.png",
        title=f"Wall stiffness and damping rendered stably on {device}, passivity controller {args.passivity}"))
    return _write(args, zmap, device, ("map.png", "points.csv", "summary.json"), f"{n / zmap.elapsed_s:.1f} points/s",
                  lost)


def _effects(args: argparse.Namespace, config: DeviceConfig, device: str, probe: ProbeParams) -> int:
    from haptics.experiments.stability.effects import DEFAULT_SOURCES, EFFECTS_DAMPING, effect_steps, run_effects
    from haptics.experiments.stability.figures import write_cycles_figure, write_effects_figure

    sources = tuple(dict.fromkeys(args.velocity or DEFAULT_SOURCES))
    n = len(effect_steps(config, sources)) * len(EFFECTS_DAMPING)
    if not args.json:
        where = _where(args)
        print(f"zwidth --effects: {n // len(EFFECTS_DAMPING)} steps x {len(EFFECTS_DAMPING)} B, K_max by bisection, "
              f"passivity {args.passivity}, from {device}, {args.duration:g} s probes, on {where}", flush=True)
    with progress("zwidth --effects", n, "bisection") as bar:
        result = run_effects(config, sources=sources, probe=probe, passivity=args.passivity == "on", seed=args.seed,
                             workers=args.workers, scheduler=args.scheduler, progress=bar)

    def figures() -> None:
        write_effects_figure(result, config, args.out / "effects.png",
                             title=f"What moves the stability boundary of a wall on {device}, "
                                   f"passivity controller {args.passivity}")
        write_cycles_figure(result, args.out / "limit_cycles.png")

    lost = written(args.out, figures)
    return _write(args, result, device, ("effects.png and limit_cycles.png", "effects.csv", "effects.json"),
                  f"{result.to_json()['runs']} points run, {len(result.cycles)} limit cycles", lost)


def _write(args: argparse.Namespace, result: Any, device: str, files: tuple[str, str, str], rate: str,
           lost: ConfigError | None) -> int:
    """A sweep's CSV and JSON summary written beside its figure (``files``: figure, CSV, JSON;
    ``lost``: the figure's error, if it could not be written), and its table printed (or the JSON,
    with ``--json``); the exit status (:func:`~haptics.cli.args.report`)."""
    figure, csv, summary_file = files
    lost = lost or written(args.out, lambda: result.write_csv(args.out / csv))
    summary = {**result.to_json(), "device": device, "probe_duration_s": args.duration}
    return report(args.out / summary_file, summary,
                  f"{result.table()}\n{figure}, {csv} and {summary_file} in {args.out}/ ({result.elapsed_s:.1f} s, "
                  f"{rate})", as_json=args.json, lost=lost)


def _validate(args: argparse.Namespace) -> int:
    from haptics.experiments.stability.validation import (
        run_validation,
        validation_cases,
        validation_json,
        validation_table,
    )
    from haptics.scenarios.catalog import scenario

    chosen = {key: tuple(v) for key, v in (("rates_Hz", args.rate), ("physical_damping_Nms_rad", args.physical_damping),
                                           ("damping_ratios", args.damping_ratio)) if v is not None}
    cases = validation_cases(**chosen)
    base, device = None, "the ideal device"
    if _own_device(args):
        base = device_config(args, scenario("wall").device)
        device = f"the ideal device made from {_described(args)}"
    check_scheduler(args.scheduler)
    out_dir(args.out)
    if not args.json:
        print(f"zwidth --validate: {len(cases)} case{'' if len(cases) == 1 else 's'} on {device}, released bare "
              f"knob, encoder difference, bisection to 0.1 %, on {_where(args)}", flush=True)
    start = time.perf_counter()
    with progress("zwidth --validate", len(cases), "case") as bar:
        rows = run_validation(cases, base=base, workers=args.workers, scheduler=args.scheduler, progress=bar)
    elapsed = time.perf_counter() - start
    summary = {"cases": validation_json(rows), "device": device, "elapsed_s": round(elapsed, 3)}
    worst = max(abs(r.measured_over_bound - 1.0) for r in rows)
    return report(args.out / "validation.json", summary,
                  f"{validation_table(rows)}\nmeasured K_max within {100 * worst:.2f} % of the eigenvalue bound (goal "
                  f"5 %); validation.json in {args.out}/ ({elapsed:.1f} s)", as_json=args.json)


def _own_device(args: argparse.Namespace) -> bool:
    """Whether the command line names a device of its own (else: the wall scene's)."""
    return args.preset is not None or args.config is not None or bool(args.believe)


def _described(args: argparse.Namespace) -> str:
    """The device the command line names, in words."""
    parts = [f"preset {args.preset}" if args.preset else "the wall scene's device"]
    if args.config is not None:
        parts.append(f"{args.config}")
    if args.believe:
        parts.append("the beliefs of --believe")
    return "the device of " + " + ".join(parts)


def _energy(args: argparse.Namespace) -> int:
    from haptics.experiments.stability.energy import EnergyExperiment, write_energy_figure
    from haptics.scenarios.catalog import scenario

    experiment = EnergyExperiment(sources=tuple(dict.fromkeys(args.velocity)), stiffness_Nm_rad=args.stiffness,
                                  damping_Nms_rad=args.damping, duration_s=args.duration, seed=args.seed)
    config = device_config(args, scenario("wall").device) if _own_device(args) else None
    out_dir(args.out)
    with progress("energy", len(experiment.sources), "source", stage=experiment.sources[0]) as bar:
        result = _run_energy(experiment, config, bar)
    lost = written(args.out, lambda: write_energy_figure(result, args.out / "energy.png"))
    return report(args.out / "energy.json", result.to_json(),
                  f"{result.table()}\nenergy.png and energy.json in {args.out}/ ({result.elapsed_s:.1f} s)",
                  as_json=args.json, lost=lost)


def _run_energy(experiment: EnergyExperiment, config: DeviceConfig | None, bar: Progress) -> EnergyResult:
    """:func:`~haptics.experiments.stability.energy.run_energy_experiment`, one source at a time, ``bar`` stepped
    after each: the same rows and traces (each run is seeded alone, with the experiment's seed, so a source's
    runs do not depend on the others), in the same order."""
    from haptics.experiments.stability.energy import EnergyResult, run_energy_experiment

    result = EnergyResult(experiment=experiment, rows=[])
    sources = experiment.sources
    for i, source in enumerate(sources):
        part = run_energy_experiment(dataclasses.replace(experiment, sources=(source,)), config)
        result.rows.extend(part.rows)
        result.traces.update(part.traces)
        result.elapsed_s += part.elapsed_s
        bar.step(then=sources[i + 1] if i + 1 < len(sources) else "")
    return result
