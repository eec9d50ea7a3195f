"""Subcommands of ``haptics`` (see :mod:`haptics.cli`): ``zwidth`` and ``energy``."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from estimation import checks
from estimation.errors import ConfigError

__all__ = ["add_parsers"]

#: Sweeps with at least this many points show a progress bar on stderr.
_PROGRESS_POINTS = 20


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``zwidth`` and ``energy`` on ``sub``."""
    from estimation import estimator_names
    from haptics.zwidth_map import Grid

    names = estimator_names()
    z = sub.add_parser("zwidth", help="sweep wall stiffness and damping: which does each velocity source render stably")
    z.add_argument("--velocity", nargs="+", choices=names, default=["encoder", "current"], metavar="NAME",
                   help="velocity sources (default: encoder current)")
    z.add_argument("--passivity", choices=("on", "off"), default="off",
                   help="passivity controller (default: %(default)s)")
    z.add_argument("--grid", default=Grid().spec(),
                   help="K_LOW:K_HIGH:N_K,B_LOW:B_HIGH:N_B, K log-spaced (N m/rad), B linear (N m s/rad) "
                        "(default: %(default)s)")
    z.add_argument("--duration", type=float, default=1.0, help="seconds of each probe (default: %(default)s)")
    z.add_argument("--config", type=Path, help="device TOML file (default: the wall scene's device)")
    z.add_argument("--ideal", type=float, metavar="B_PHYS",
                   help="the ideal device of the sampled-data theory with this physical damping, N m s/rad")
    z.add_argument("--seed", type=int, default=0, help="seed of the sweep (default: %(default)s)")
    z.add_argument("--workers", type=int, help="local processes (default: one per core)")
    z.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run the points on this Dask scheduler")
    z.add_argument("--out", type=Path, default=Path("zwidth"),
                   help="directory for map.png, points.csv and summary.json (default: %(default)s)")
    z.add_argument("--json", action="store_true", help="print the JSON summary instead of the table")
    z.set_defaults(handler=_zwidth)

    e = sub.add_parser("energy", help="passivity controller on and off: observed against true energy per source")
    e.add_argument("--velocity", nargs="+", choices=names, default=["encoder", "current", "fused"], metavar="NAME",
                   help="velocity sources (default: encoder current fused)")
    e.add_argument("--stiffness", type=float, default=2.0, help="wall K, N m/rad (default: %(default)s)")
    e.add_argument("--damping", type=float, default=0.002, help="wall B, N m s/rad (default: %(default)s)")
    e.add_argument("--duration", type=float, default=4.0, help="seconds per run (default: %(default)s)")
    e.add_argument("--config", type=Path, help="device TOML file (default: the wall scene's device)")
    e.add_argument("--seed", type=int, default=0, help="seed of the sensors' noise (default: %(default)s)")
    e.add_argument("--out", type=Path, default=Path("energy"),
                   help="directory for energy.png and energy.json (default: %(default)s)")
    e.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    e.set_defaults(handler=_energy)


def _out_dir(path: Path) -> None:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError("out", str(path), f"a directory that can be created ({error.strerror})") from None


def _zwidth(args: argparse.Namespace) -> int:
    from haptics.config import load_config
    from haptics.scenarios import scenario
    from haptics.zwidth import ProbeParams, ideal_device
    from haptics.zwidth_figures import write_map_figure
    from haptics.zwidth_map import parse_grid, sweep

    grid = parse_grid(args.grid)
    probe = ProbeParams(duration_s=checks.positive("duration", args.duration))
    if args.ideal is not None and args.config is not None:
        raise ConfigError("ideal", args.ideal, "either --ideal or --config, not both")
    base = scenario("wall").device
    if args.ideal is not None:
        if not (math.isfinite(args.ideal) and args.ideal >= 0):
            raise ConfigError("ideal", args.ideal, "a physical damping >= 0, N m s/rad")
        config, device = ideal_device(args.ideal, base.simulation.tick_s), f"ideal, b = {args.ideal:g} N m s/rad"
    elif args.config is not None:
        config, device = load_config(args.config, base=base), str(args.config)
    else:
        config, device = base, "the wall scene's"
    sources = tuple(dict.fromkeys(args.velocity))
    _out_dir(args.out)
    n = len(sources) * grid.n_k * grid.n_b
    where = args.scheduler or f"{args.workers or 'all'} local workers"
    if not args.json:
        print(f"zwidth: {len(sources)} sources x {grid.n_k} K x {grid.n_b} B = {n} points, passivity "
              f"{args.passivity}, device {device}, {args.duration:g} s probes, on {where}", flush=True)
    zmap = sweep(sources, grid, config, probe=probe, passivity=args.passivity == "on", seed=args.seed,
                 workers=args.workers, scheduler=args.scheduler, progress=n >= _PROGRESS_POINTS)
    write_map_figure(zmap, config, args.out / "map.png", title=f"device {device}, passivity {args.passivity}")
    zmap.write_csv(args.out / "points.csv")
    summary = {**zmap.to_json(), "device": device, "probe_duration_s": args.duration}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if args.json:
        print(json.dumps(summary))
    else:
        print(zmap.table())
        print(f"map.png, points.csv and summary.json in {args.out}/ ({zmap.elapsed_s:.1f} s, "
              f"{n / zmap.elapsed_s:.1f} points/s)")
    return 0


def _energy(args: argparse.Namespace) -> int:
    from haptics.config import load_config
    from haptics.energy_experiment import EnergyExperiment, run_energy_experiment, write_energy_figure
    from haptics.scenarios import scenario

    experiment = EnergyExperiment(sources=tuple(dict.fromkeys(args.velocity)), stiffness_Nm_rad=args.stiffness,
                                  damping_Nms_rad=args.damping, duration_s=args.duration, seed=args.seed)
    config = None if args.config is None else load_config(args.config, base=scenario("wall").device)
    _out_dir(args.out)
    result = run_energy_experiment(experiment, config)
    write_energy_figure(result, args.out / "energy.png")
    summary = result.to_json()
    (args.out / "energy.json").write_text(json.dumps(summary, indent=2) + "\n")
    if args.json:
        print(json.dumps(summary))
    else:
        print(result.table())
        print(f"energy.png and energy.json in {args.out}/ ({result.elapsed_s:.1f} s)")
    return 0
