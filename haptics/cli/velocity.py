"""Subcommands of ``haptics`` (see :mod:`haptics.cli.main`): ``velocity-experiment``."""

from __future__ import annotations

import argparse
from pathlib import Path

from haptics.cli.args import add_device_options, device_config, out_dir, report, seed, speeds, written
from haptics.experiments.progress import progress

__all__ = ["add_parsers"]


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``velocity-experiment`` on ``sub``."""
    exp = sub.add_parser("velocity-experiment",
                         help="reproduce the paper's velocity experiment on the simulated device")
    add_device_options(exp, "the built-in device (the paper's bench)")
    exp.add_argument("--out", type=Path, default=Path("velocity-experiment"),
                     help="directory for the PNG figures and results.json (default: %(default)s)")
    exp.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    exp.add_argument("--seed", type=seed, default=0, help="seed of the sensors' noise (default: %(default)s)")
    exp.add_argument("--speeds", type=speeds, help="held speeds, rev/s, comma-separated")
    exp.add_argument("--hold", type=float, help="seconds scored at each held speed (default 5)")
    exp.set_defaults(handler=_velocity_experiment)


def _velocity_experiment(args: argparse.Namespace) -> int:
    from haptics.experiments.velocity.experiment import VelocityExperiment, default_variants, run_velocity_experiment
    from haptics.experiments.velocity.figures import write_figures

    config = device_config(args)
    # the configuration's [estimators.variants], or the built-in ones
    options: dict[str, object] = {"seed": args.seed, "variants": config.variants or default_variants()}
    if args.speeds is not None:
        options["speeds_rev_s"] = args.speeds
    if args.hold is not None:
        options["hold_s"] = args.hold
    experiment = VelocityExperiment(**options)
    out_dir(args.out)
    if not args.json:
        print(f"velocity experiment: {len(experiment.speeds_rev_s)} held speeds, "
              f"{len(experiment.sine_frequencies_Hz)} sinusoids, {len(experiment.variants)} estimators",
              flush=True)
    # two stages: the runs (the experiment reports nothing while it runs), then the figures
    runs = (f"{len(experiment.speeds_rev_s)} held speeds, {len(experiment.load_frequencies_Hz)} load swings, "
            f"{len(experiment.sine_frequencies_Hz)} sinusoids")
    with progress("velocity-experiment", 2, "stage", stage=runs) as bar:
        result = run_velocity_experiment(config, experiment)
        bar.step(then="figures")
        lost = written(args.out, lambda: write_figures(result, args.out))
        bar.step(then="")
    return report(args.out / "results.json", result.to_json(),
                  f"{result.table()}\nfigures and results.json in {args.out}/ ({result.elapsed_s:.1f} s)",
                  as_json=args.json, lost=lost)
