"""The ``haptics`` command line.

Errors in what the user gave (a bad config file, a bad option value) print one line,
``haptics: error: ...``, and exit with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from estimation.errors import ConfigError, HapticsError
from haptics.config import DeviceConfig, dump_config, load_config

__all__ = ["main"]

#: Modules that add further subcommands: each has ``add_parsers(sub)``, which registers its
#: commands with a ``handler(args) -> int`` default.
_EXTENSIONS = ("haptics.cli_stability", "haptics.cli_link")


def _speeds(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of speeds in rev/s") from None
    return values


class _Parser(argparse.ArgumentParser):
    """argparse, with its usage errors on one line (``haptics: error: ...``, exit status 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"haptics: error: {message}\n")


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a non-negative integer")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number")
    return value


def _parser() -> argparse.ArgumentParser:
    from estimation import estimator_names
    from haptics.scenarios import SCENARIOS

    parser = _Parser(prog="haptics", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    run = sub.add_parser("run", help="run the haptic loop on a scene (the simulated device by default)")
    run.add_argument("scene", choices=SCENARIOS, help="the scene")
    run.add_argument("--velocity", choices=estimator_names(), default="current",
                     help="velocity source for force (default: %(default)s)")
    run.add_argument("--shadow", default="all",
                     help="estimators run beside it, comma-separated, 'all' or 'none' (default: all)")
    run.add_argument("--observer-velocity", choices=estimator_names(),
                     help="estimator the passivity observer uses (default: the velocity source)")
    run.add_argument("--duration", type=_positive_float, help="seconds to run (default: the scene's)")
    run.add_argument("--realtime", action="store_true", help="pace ticks to the wall clock (default: lockstep)")
    run.add_argument("--device", default="sim", metavar="sim|serial:PORT",
                     help="the simulated device, or a board on a serial port (default: %(default)s)")
    run.add_argument("--clock", choices=("board", "host"),
                     help="with a board and --realtime: pace on its frames or the host clock (default: board)")
    run.add_argument("--rate", type=_positive_float, help="loop rate in Hz (default: the config's tick, 1000)")
    run.add_argument("--config", type=Path,
                     help="device TOML file; its sections replace the scene's device's (default: none)")
    run.add_argument("--passivity", choices=("on", "off"), default="on",
                     help="passivity controller (default: %(default)s); the observer always runs")
    run.add_argument("--vehicle-speed", type=_positive_float, default=20.0,
                     help="steer-by-wire: vehicle speed, m/s (default: %(default)s)")
    run.add_argument("--maneuver", choices=("sine", "step"), default="sine",
                     help="steer-by-wire: the driver's steering script (default: %(default)s)")
    run.add_argument("--seed", type=_seed, default=0, help="seed of the sensors' noise (default: %(default)s)")
    run.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    run.add_argument("--record", type=Path, metavar="FILE.rrd", help="record the run to a Rerun file")
    run.add_argument("--spawn", action="store_true", help="also stream the recording to a Rerun viewer")

    rep = sub.add_parser("replay", help="list a recording's contact events, re-estimate them offline")
    rep.add_argument("file", type=Path, help="a .rrd file written by haptics run --record")
    rep.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    rep.add_argument("--event", type=int, metavar="N", help="open the viewer at contact event N")
    rep.add_argument("--estimator", choices=estimator_names(), help="re-estimate the run offline with this estimator")

    exp = sub.add_parser("velocity-experiment",
                         help="reproduce the paper's velocity experiment on the simulated device")
    exp.add_argument("--config", type=Path, help="device TOML file (default: the built-in device)")
    exp.add_argument("--out", type=Path, default=Path("velocity-experiment"),
                     help="directory for the PNG figures and results.json (default: %(default)s)")
    exp.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    exp.add_argument("--seed", type=_seed, default=0, help="seed of the sensors' noise (default: %(default)s)")
    exp.add_argument("--speeds", type=_speeds, help="held speeds, rev/s, comma-separated")
    exp.add_argument("--hold", type=float, help="seconds scored at each held speed (default 5)")

    cfg = sub.add_parser("config", help="print the default device configuration as TOML")
    cfg.add_argument("--config", type=Path, help="print this file's configuration, completed, instead")

    import importlib

    for module in _EXTENSIONS:
        importlib.import_module(module).add_parsers(sub)
    return parser


def out_dir(path: Path) -> Path:
    """``path``, created if need be, for an experiment's figures and JSON.

    Raises
    ------
    ConfigError
        (key ``out``) if it cannot be created.
    """
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError("out", str(path), f"a directory that can be created ({error.strerror})") from None
    return path


def report(path: Path, summary: dict[str, Any], text: str, *, as_json: bool) -> None:
    """Write ``summary`` to ``path`` as indented JSON, then print it on one line (``as_json``) or ``text``."""
    path.write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary) if as_json else text)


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
    out_dir(args.out)
    if not args.json:
        print(f"velocity experiment: {len(experiment.speeds_rev_s)} held speeds, "
              f"{len(experiment.sine_frequencies_Hz)} sinusoids, {len(experiment.variants)} estimators",
              flush=True)
    result = run_velocity_experiment(config, experiment)
    write_figures(result, args.out)
    report(args.out / "results.json", result.to_json(),
           f"{result.table()}\nfigures and results.json in {args.out}/ ({result.elapsed_s:.1f} s)", as_json=args.json)
    return 0


def _shadows(text: str, source: str) -> tuple[str, ...] | None:
    from estimation import estimator_names

    if text == "all":
        return None
    if text == "none":
        return ()
    names = tuple(x for x in text.split(",") if x)
    for name in names:
        if name not in estimator_names():
            raise ConfigError("shadow", name, f"all, none, or names among {', '.join(estimator_names())}")
    return tuple(n for n in names if n != source)


def _run(args: argparse.Namespace) -> int:
    from haptics.config import MIN_SUBSTEPS
    from haptics.link_run import link_loop, serial_port
    from haptics.loop import LoopParams
    from haptics.passivity import PassivityParams
    from haptics.run_report import format_summary
    from haptics.scenarios import scenario

    sc = scenario(args.scene, vehicle_speed_m_s=args.vehicle_speed, maneuver=args.maneuver)
    config = sc.device if args.config is None else load_config(args.config, base=sc.device)
    if args.rate is not None:
        # the same physics step where it fits, never fewer than MIN_SUBSTEPS per tick
        tick = 1.0 / args.rate
        substeps = max(MIN_SUBSTEPS, round(tick / config.simulation.physics_step_s))
        config = dataclasses.replace(config, simulation=dataclasses.replace(
            config.simulation, tick_s=tick, physics_step_s=tick / substeps))
    params = LoopParams(velocity=args.velocity, shadows=_shadows(args.shadow, args.velocity),
                        observer_velocity=args.observer_velocity, realtime=args.realtime, clock=args.clock,
                        passivity=PassivityParams(enabled=args.passivity == "on"))
    port = serial_port(args.device)
    recording = None
    if args.record is not None:
        from haptics.recording import RecordingParams

        spawn = args.spawn and _has_display()
        if args.spawn and not spawn:
            print("haptics: no display here: recording to the file only", file=sys.stderr)
        recording = RecordingParams(path=args.record, spawn=spawn)
    if port is None:
        loop = sc.loop(params, config=config, seed=args.seed, recording=recording)
    else:
        loop = link_loop(sc, port, params, config=config, recording=recording)
    stopped = []

    def stop(signum: int, _frame: object) -> None:
        stopped.append(signum)
        loop.request_stop()

    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        if recording is not None:
            print(f"recording to {args.record}", file=sys.stderr, flush=True)
        result = loop.run(args.duration or sc.duration_s)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if port is not None:
            loop.device.close()
    result.scene = sc.name
    summary = result.summary()
    print(json.dumps(summary) if args.json else format_summary(summary))
    return 128 + stopped[0] if stopped else 0


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _replay(args: argparse.Namespace) -> int:
    from haptics.replay import format_events, read_recording, reestimate

    recording = read_recording(args.file)
    if recording.salvaged:
        print(f"haptics: warning: {args.file} ends in a block torn by a kill; read up to tick "
              f"{recording.ticks}, its last completed block", file=sys.stderr)
    if args.event is not None:
        events = recording.events
        if not 0 <= args.event < len(events):
            raise ConfigError("event", args.event, f"an event index from 0 to {len(events) - 1}")
        tick = events[args.event]["onset_tick"]
        if not _has_display():
            print(f"no display here: open {args.file} in the Rerun viewer (rerun {args.file}) "
                  f"and go to tick {tick} on the tick timeline")
            return 0
        import subprocess
        import tempfile

        from haptics.recording import APPLICATION_ID

        release = events[args.event]["release_tick"]
        end = recording.ticks if release < 0 else release
        layout = Path(tempfile.mkdtemp()) / f"event{args.event}.rbl"
        recording.blueprint((max(0, tick - 200), end + 200)).save(APPLICATION_ID, layout)
        subprocess.Popen([sys.executable, "-m", "rerun", str(args.file), str(layout)], start_new_session=True)
        print(f"viewer opened on {args.file} with ticks {max(0, tick - 200)} to {end + 200} selected: "
              f"event {args.event} starts at tick {tick}")
        return 0

    offline = reestimate(recording, args.estimator) if args.estimator else None
    if args.json:
        print(json.dumps({"file": str(args.file), "properties": recording.run, "events": recording.events,
                          "reestimated": offline}))
    else:
        print(format_events(recording, offline))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "run":
            return _run(args)
        if args.command == "replay":
            return _replay(args)
        if args.command == "velocity-experiment":
            return _velocity_experiment(args)
        if hasattr(args, "handler"):
            return args.handler(args)
        print(dump_config(_load(args.config)), end="")
        return 0
    except HapticsError as error:
        print(f"haptics: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
