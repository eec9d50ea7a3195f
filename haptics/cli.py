"""The ``haptics`` command line.

Errors in what the user gave (a bad config file, a bad option value) print one line,
``haptics: error: ...``, and exit with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from estimation.errors import ConfigError
from haptics.config import DeviceConfig, dump_config, load_config

__all__ = ["main"]


def _speeds(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of speeds in rev/s") from None
    return values


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="haptics", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    exp = sub.add_parser("velocity-experiment",
                         help="reproduce the paper's velocity experiment on the simulated device")
    exp.add_argument("--config", type=Path, help="device TOML file (default: the built-in device)")
    exp.add_argument("--out", type=Path, default=Path("velocity-experiment"),
                     help="directory for the PNG figures and results.json (default: %(default)s)")
    exp.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    exp.add_argument("--seed", type=int, default=0, help="seed of the sensors' noise (default: %(default)s)")
    exp.add_argument("--speeds", type=_speeds, help="held speeds, rev/s, comma-separated")
    exp.add_argument("--hold", type=float, help="seconds scored at each held speed (default 5)")

    cfg = sub.add_parser("config", help="print the default device configuration as TOML")
    cfg.add_argument("--config", type=Path, help="print this file's configuration, completed, instead")
    return parser


def _load(path: Path | None) -> DeviceConfig:
    return DeviceConfig() if path is None else load_config(path)


def _velocity_experiment(args: argparse.Namespace) -> int:
    from haptics.velocity_experiment import VelocityExperiment, run_velocity_experiment
    from haptics.velocity_figures import write_figures

    config = _load(args.config)
    options: dict[str, object] = {"seed": args.seed}
    if args.speeds is not None:
        options["speeds_rev_s"] = args.speeds
    if args.hold is not None:
        options["hold_s"] = args.hold
    experiment = VelocityExperiment(**options)
    if not args.json:
        print(f"velocity experiment: {len(experiment.speeds_rev_s)} held speeds, "
              f"{len(experiment.sine_frequencies_Hz)} sinusoids, {len(experiment.variants)} estimators",
              flush=True)
    result = run_velocity_experiment(config, experiment)
    write_figures(result, args.out)
    summary = result.to_json()
    (args.out / "results.json").write_text(json.dumps(summary, indent=2) + "\n")
    if args.json:
        print(json.dumps(summary))
    else:
        print(result.table())
        print(f"figures and results.json in {args.out}/ ({result.elapsed_s:.1f} s)")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "velocity-experiment":
            return _velocity_experiment(args)
        print(dump_config(_load(args.config)), end="")
        return 0
    except ConfigError as error:
        print(f"haptics: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
