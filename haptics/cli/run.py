"""Subcommands of ``haptics`` (see :mod:`haptics.cli.main`): ``run``, ``replay`` and ``config``."""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from estimation.errors import ConfigError
from haptics.cli.args import (
    INCOMPLETE,
    add_device_options,
    add_realtime_options,
    believe,
    device_config,
    has_display,
    positive_float,
    realtime_params,
    seed,
    warn_step,
)
from haptics.device.config import dump_config

if TYPE_CHECKING:
    import subprocess

__all__ = ["add_parsers"]

#: The web viewer's default port (its page; the recording's data on the next one).
WEB_PORT = 9090


def _port(text: str) -> int:
    """A TCP port with a free one after it (the web viewer's page, then its data)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 1 <= value <= 65534:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port from 1 to 65534")
    return value


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``run``, ``replay`` and ``config`` on ``sub``."""
    from estimation import estimator_names, estimator_plugin_failures
    from haptics.loop.params import Clock
    from haptics.scenarios.catalog import Maneuver, scenario_names, scenario_plugin_failures
    from haptics.scenarios.devices import device_kinds, device_plugin_failures

    # the plug-ins are loaded here, for the choices: each one left out is one line on stderr
    for failure in (*estimator_plugin_failures(), *scenario_plugin_failures(), *device_plugin_failures()):
        print(f"haptics: warning: {failure}", file=sys.stderr)
    own = [kind for kind in device_kinds() if kind not in ("sim", "serial")]
    run = sub.add_parser("run", help="run the haptic loop on a scene (the simulated device by default)")
    run.add_argument("scene", choices=scenario_names(), help="the scene")
    run.add_argument("--velocity", choices=estimator_names(), default="current",
                     help="velocity source for force (default: %(default)s)")
    run.add_argument("--shadow", default="all",
                     help="estimators run beside it, comma-separated, 'all' or 'none' (default: all)")
    run.add_argument("--observer-velocity", choices=estimator_names(),
                     help="estimator the passivity observer uses (default: the velocity source)")
    run.add_argument("--duration", type=positive_float, help="seconds to run (default: the scene's)")
    run.add_argument("--realtime", action="store_true", help="pace ticks to the wall clock (default: lockstep)")
    add_realtime_options(run, "with --realtime: run the loop")
    plugged = ", or a plug-in's device" if own else ""
    run.add_argument("--device", default="sim", metavar="sim|serial:PORT" + "".join(f"|{k}[:ARGS]" for k in own),
                     help=f"the simulated device, a board on a serial port{plugged} (default: %(default)s)")
    run.add_argument("--clock", choices=[c.value for c in Clock],
                     help="with a board and --realtime: pace on its frames or the host clock (default: board)")
    run.add_argument("--rate", type=positive_float, help="loop rate in Hz (default: the config's tick, 1000)")
    add_device_options(run, "the scene's device")
    run.add_argument("--passivity", choices=("on", "off"), default="on",
                     help="passivity controller (default: %(default)s); the observer always runs")
    run.add_argument("--vehicle-speed", type=positive_float, default=20.0,
                     help="steer-by-wire: vehicle speed, m/s (default: %(default)s)")
    run.add_argument("--maneuver", choices=[m.value for m in Maneuver], default=Maneuver.SINE.value,
                     help="steer-by-wire: the driver's steering script (default: %(default)s)")
    run.add_argument("--seed", type=seed, default=0, help="seed of the sensors' noise (default: %(default)s)")
    run.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    run.add_argument("--record", type=Path, metavar="FILE.rrd", help="record the run to a Rerun file")
    run.add_argument("--spawn", action="store_true", help="also stream the recording to a Rerun viewer")
    run.add_argument("--web", action="store_true",
                     help="also show the run live in Rerun's web viewer, served on this machine until Ctrl-C "
                          "(recorded to a temporary file without --record)")
    run.add_argument("--port", type=_port,
                     help=f"with --web: the viewer's page; the recording's data on PORT+1 (default: {WEB_PORT})")

    run.set_defaults(handler=_run)

    rep = sub.add_parser("replay", help="list a recording's contact events, re-estimate them offline")
    rep.add_argument("file", type=Path, help="a .rrd file written by haptics run --record")
    rep.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    rep.add_argument("--event", type=int, metavar="N", help="open the viewer at contact event N")
    rep.add_argument("--estimator", choices=estimator_names(), help="re-estimate the run offline with this estimator")
    rep.add_argument("--believe", type=believe, action="append", metavar="KEY=VALUE",
                     help="with --estimator: the motor model the offline estimator believes instead of the run's, "
                          "as haptics run --believe gives it (a factor of the recorded plant's); repeatable")
    rep.add_argument("--web", action="store_true",
                     help="serve the recording to Rerun's web viewer on this machine until Ctrl-C, and print its URL")
    rep.add_argument("--port", type=_port,
                     help=f"with --web: the viewer's page; the recording's data on PORT+1 (default: {WEB_PORT})")
    # haptics run --web starts haptics replay --web on the file it writes: wait for its first
    # block, stop when the run's process is gone
    rep.add_argument("--of-run", type=int, metavar="PID", help=argparse.SUPPRESS)
    rep.set_defaults(handler=_replay)

    cfg = sub.add_parser("config", help="print the default device configuration as TOML")
    add_device_options(cfg, "the built-in device")
    cfg.set_defaults(handler=_config)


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
    from haptics.device.config import AUTO_STEP, MIN_SUBSTEPS, tick_of_rate
    from haptics.loop.params import LoopParams
    from haptics.loop.passivity import PassivityParams
    from haptics.scenarios.catalog import scenario

    sc = scenario(args.scene, vehicle_speed_m_s=args.vehicle_speed, maneuver=args.maneuver)
    config = device_config(args, sc.device, warn=False)
    if args.rate is not None:
        # "auto" derives the step for the new tick; an explicit step is kept where it fits, never
        # fewer than MIN_SUBSTEPS per tick
        tick = tick_of_rate("rate", args.rate)
        step = config.simulation.physics_step_s
        if step != AUTO_STEP:
            step = tick / max(MIN_SUBSTEPS, round(tick / step))
        config = dataclasses.replace(config, simulation=dataclasses.replace(
            config.simulation, tick_s=tick, physics_step_s=step))
    warn_step(config)
    params = LoopParams(velocity=args.velocity, shadows=_shadows(args.shadow, args.velocity),
                        observer_velocity=args.observer_velocity, realtime=args.realtime, clock=args.clock,
                        passivity=PassivityParams(enabled=args.passivity == "on"))
    if args.record is not None and args.config is not None and args.record.resolve() == args.config.resolve():
        raise ConfigError("record", str(args.record), "a file other than the configuration file (--config)")
    rt = realtime_params(args)
    if rt.any and not args.realtime:
        raise ConfigError("realtime", False, "--realtime with --rt-priority, --lock-memory or --cpu (the real-time "
                                             "settings are for a loop paced to the wall clock)")
    port = _web_port(args)
    if not args.web:
        return _run_loop(args, sc, config, params, args.record)
    import shutil
    import tempfile

    from haptics.record.recorder import RecordingParams
    from haptics.record.web import check_ports

    check_ports(port)  # before the run, not once it is under way
    scratch = None
    if args.record is None:
        scratch = Path(tempfile.mkdtemp(prefix="haptics-run-"))
    record = args.record or scratch / f"{sc.name}.rrd"
    RecordingParams(path=record)  # a file it can write, before the viewer starts
    viewer = _serve_run(record, port)
    try:
        failed = _viewer_started(viewer)
        if failed is not None:
            return failed  # 2: it said why, on stderr; 128 + N: stopped by signal N meanwhile
        code = _run_loop(args, sc, config, params, record)
        if code == 0:
            _serve_until_stopped(viewer)
        return code
    finally:
        _stop_viewer(viewer)
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)


def _run_loop(args: argparse.Namespace, sc: Any, config: Any, params: Any, record: Path | None) -> int:
    """Run the loop, recording to ``record`` if given, and print its summary; 128 + the signal's
    number if SIGINT or SIGTERM stopped it, else 0."""
    from haptics.loop.report import format_summary
    from haptics.scenarios.devices import device_loop

    recording = None
    if record is not None:
        from haptics.record.recorder import RecordingParams

        spawn = args.spawn and has_display()
        if args.spawn and not spawn:
            print("haptics: no display here: recording to the file only", file=sys.stderr)
        recording = RecordingParams(path=record, spawn=spawn)
    loop = device_loop(sc, args.device, params, config=config, seed=args.seed, recording=recording)
    close = getattr(loop.device, "close", None)
    stopped = []

    def stop(signum: int, _frame: object) -> None:
        stopped.append(signum)
        loop.request_stop()

    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    realtime = None
    try:
        if args.realtime:
            result, realtime = _run_realtime(args, sc, config, params, loop, record if recording else None)
        else:
            if recording is not None:
                print(f"recording to {record}", file=sys.stderr, flush=True)
            result = loop.run(args.duration or sc.duration_s)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if close is not None:
            close()
    result.scene = sc.name
    summary = result.summary()
    if realtime is not None:
        summary["realtime"] = realtime
    lost = _what_was_lost(summary)
    text = format_summary(summary, result.describe_scene)
    print(json.dumps(summary) if args.json else "\n".join([*(f"LOST: {what}" for what in lost), text]), flush=True)
    if stopped:
        return 128 + stopped[0]
    return INCOMPLETE if lost else 0


def _what_was_lost(summary: dict[str, Any]) -> list[str]:
    """What a run that went to its end lost: its recording, or the frames of its board (all of them,
    or all from a tick on: a board that went silent or was lost and did not come back)."""
    lost = []
    if summary.get("recording_error"):
        lost.append(f"the recording failed during the run ({summary['recording_error']}); the file holds what "
                    "was flushed before it")
    link = summary.get("link")
    if link is not None and link["frames"] == 0:
        lost.append("the board sent no valid frame: nothing was rendered")
    elif link is not None and link["silent_from_tick"] is not None:
        silent = link["silent_from_tick"]
        lost.append(f"the board sent no valid frame from tick {silent} to the end ({summary['ticks'] - silent} "
                    "ticks): nothing was rendered from then on")
    return lost


def _run_realtime(args: argparse.Namespace, sc: Any, config: Any, params: Any, loop: Any,
                  record: Path | None) -> tuple[Any, dict[str, Any]]:
    """The run paced to the wall clock under its real-time settings
    (:class:`~haptics.loop.realtime.RealtimeSession`), after a short calibration of whether the
    machine can hold its rate (on a lockstep twin of the loop, on the simulated device): a rate it
    cannot hold is refused in one line, unless ``--rt-best-effort``. Returns the result and the
    settings' report (with the calibration), whose warnings are also printed on stderr."""
    from haptics.loop.realtime import RealtimeSession, calibrate_rate

    rt = realtime_params(args)
    with RealtimeSession(rt) as session:
        twin = sc.loop(dataclasses.replace(params, realtime=False), config=config, seed=args.seed)
        calibration = calibrate_rate(twin)
        if not calibration.holds:
            if not rt.best_effort:
                raise ConfigError("rate", round(1e6 / calibration.period_us, 3), "a rate this machine can hold ("
                                  f"{calibration.describe()}; --rt-best-effort runs anyway)")
            print(f"haptics: warning: {calibration.describe()}", file=sys.stderr)
        if record is not None:
            print(f"recording to {record}", file=sys.stderr, flush=True)
        result = loop.run(args.duration or sc.duration_s)
    report = session.report(duty=result.timing.get("duty"))
    report["calibration"] = {"tick_mean_us": calibration.tick_mean_us, "per_tick_us": round(calibration.per_tick_us, 3),
                             "spin_margin_us": calibration.spin_margin_us,
                             "wakeup_p99_us": calibration.wakeup_p99_us, "holds": calibration.holds}
    for warning in session.refusals() + report["warnings"]:
        print(f"haptics: warning: {warning}", file=sys.stderr)
    return result, report


def _web_port(args: argparse.Namespace) -> int:
    if args.port is not None and not args.web:
        raise ConfigError("port", args.port, "--web with it (the web viewer's port)")
    return WEB_PORT if args.port is None else args.port


def _serve_run(path: Path, port: int) -> subprocess.Popen[str]:
    """``haptics replay PATH --web`` in a child process at a lower priority, following the file
    the run writes: its reading and sending never hold up the loop's ticks."""
    import os
    import subprocess

    sys.stderr.flush()
    return subprocess.Popen([sys.executable, "-m", "haptics", "replay", str(path), "--web", "--port", str(port),
                             "--of-run", str(os.getpid())], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, text=True)


class _SignalledError(Exception):
    """SIGINT or SIGTERM while the web viewer starts."""


def _viewer_started(viewer: subprocess.Popen[str]) -> int | None:
    """Wait for the web viewer's servers to start (its imports done before the loop's first tick)
    and print its URL on stderr (stdout is the run's summary); the exit status if it did not: 2
    if it ended instead (it said why), 128 + N if signal N came first."""

    def interrupt(signum: int, _frame: object) -> None:
        raise _SignalledError(signum)

    previous = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        assert viewer.stdout is not None
        line = viewer.stdout.readline()
    except _SignalledError as stopped:
        return 128 + stopped.args[0]
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if not line.startswith("web viewer:"):
        viewer.wait()
        return 2
    print(line, end="", file=sys.stderr, flush=True)
    return None


def _stop_viewer(viewer: subprocess.Popen[str]) -> int:
    """End the web viewer's child process; its exit status."""
    import subprocess

    if viewer.poll() is None:
        viewer.send_signal(signal.SIGTERM)
    try:
        return viewer.wait(timeout=10)
    except subprocess.TimeoutExpired:
        viewer.kill()
        return viewer.wait()


def _serve_until_stopped(viewer: subprocess.Popen[str]) -> None:
    """After the run: the web viewer goes on showing it until Ctrl-C (or SIGTERM)."""
    if viewer.poll() is not None:
        return
    print("haptics: the run is over; the web viewer still shows it: Ctrl-C to stop", file=sys.stderr, flush=True)

    def forward(_signum: int, _frame: object) -> None:
        if viewer.poll() is None:
            viewer.send_signal(signal.SIGTERM)

    previous = {sig: signal.signal(sig, forward) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        viewer.wait()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _replay(args: argparse.Namespace) -> int:
    from haptics.record.replay import format_events, read_recording, reestimate

    port = _web_port(args)
    if args.web:
        if args.estimator or args.json:
            raise ConfigError("estimator" if args.estimator else "json", args.estimator or True,
                              "no --web with it: --web serves the recording and prints only its URL")
        return _replay_web(args, port)
    recording = read_recording(args.file)
    for warning in recording.warnings(args.file):
        print(f"haptics: warning: {warning}", file=sys.stderr)
    if args.event is not None:
        from haptics.record.web import event_ticks, viewer_blueprint

        first, last = event_ticks(recording, args.event)
        tick = recording.events[args.event]["onset_tick"]
        if not has_display():
            print(f"no display here: open {args.file} in the Rerun viewer ({sys.executable} -m rerun {args.file}) "
                  f"and go to tick {tick} on the tick timeline")
            return 0
        import subprocess
        import tempfile

        from haptics.record.recorder import APPLICATION_ID

        layout = Path(tempfile.mkdtemp()) / f"event{args.event}.rbl"
        viewer_blueprint(recording, (first, last)).save(APPLICATION_ID, layout)
        subprocess.Popen([sys.executable, "-m", "rerun", str(args.file), str(layout)], start_new_session=True)
        print(f"viewer opened on {args.file} with ticks {first} to {last} selected: "
              f"event {args.event} starts at tick {tick}")
        return 0

    if args.believe and not args.estimator:
        given = ",".join(f"{k}={v}" for k, v in args.believe[0].items())
        raise ConfigError("believe", given, "--estimator with it (the re-estimation's beliefs)")
    offline = reestimate(recording, args.estimator, args.believe or ()) if args.estimator else None
    if args.json:
        print(json.dumps({"file": str(args.file), "properties": recording.run, "events": recording.events,
                          "reestimated": offline}))
    else:
        print(format_events(recording, offline))
    return 0


def _replay_web(args: argparse.Namespace, port: int) -> int:
    """``haptics replay FILE --web``: serve until SIGINT or SIGTERM, the way to stop it (exit 0)."""
    import os

    from haptics.record.web import WebReplay

    stopped: list[int] = []

    def stop(signum: int, _frame: object) -> None:
        stopped.append(signum)

    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    if args.of_run is not None:
        os.nice(10)  # beside a run's loop: its ticks come first
    web = WebReplay(args.file, port, args.event)

    def running() -> bool:  # started by haptics run --web: as long as the run's process
        return not stopped and (args.of_run is None or os.getppid() == args.of_run)

    try:
        if web.open(wait=running if args.of_run is not None else None,
                    started=lambda url: print(f"web viewer: {url}", flush=True)) is None:
            return 0  # the run stopped before its first block
        print(web.describe(run=args.of_run is not None), file=sys.stderr, flush=True)
        web.follow(running, report=lambda line: print(line, file=sys.stderr, flush=True))
    finally:
        web.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


def _config(args: argparse.Namespace) -> int:
    print(dump_config(device_config(args)), end="")
    return 0
