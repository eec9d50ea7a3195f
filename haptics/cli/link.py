"""Subcommands of ``haptics`` (see :mod:`haptics.cli.main`): ``emulate``, a device board on a pseudo-terminal."""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

from estimation.errors import ConfigError
from haptics.cli.args import add_device_options, add_realtime_options, device_config, realtime_params, seed

__all__ = ["add_parsers"]


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register this module's subcommands on ``sub``."""
    from haptics.scenarios.catalog import rotary_scenario_names

    em = sub.add_parser("emulate", help="run a device board emulator on a pseudo-terminal (prints its port)")
    em.add_argument("scene", choices=rotary_scenario_names(),
                    help="the rotary scenario whose device and scripted hand the board runs")
    add_device_options(em, "the scenario's device")
    em.add_argument("--seed", type=seed, default=0, help="seed of the sensors' noise (default: %(default)s)")
    em.add_argument("--axes", type=int, default=1, help="motor axes, 1 or 2 (default: %(default)s)")
    em.add_argument("--watchdog-ms", type=int, default=50,
                    help="motors off after this long without a kicking command (default: %(default)s)")
    em.add_argument("--link", type=Path, metavar="PATH",
                    help="keep a symbolic link here to the current pseudo-terminal (a host reconnects to it)")
    em.add_argument("--inject", default="", metavar="KIND@TICK[:S],...",
                    help="link faults on board ticks: corrupt, drop, stall:S, unplug:S (e.g. drop@800,unplug@900:0.2)")
    add_realtime_options(em, "run the board (as its timer interrupt would)")
    em.add_argument("--firmware", action="store_true",
                    help="the board logic is the firmware's C core (built with the system C compiler on first "
                         "use) instead of the Python emulator's; it also takes standalone RENDER frames")
    em.set_defaults(handler=_emulate)


def _emulate(args: argparse.Namespace) -> int:
    import numpy as np

    from haptics.link.emulator import BoardEmulator, BoardParams, parse_injections
    from haptics.loop.realtime import RealtimeSession
    from haptics.scenarios.catalog import scenario

    rt = realtime_params(args)
    sc = scenario(args.scene)
    config = device_config(args, sc.device)
    if not 0 <= args.watchdog_ms <= 0xFFFF:  # before it is made seconds: 1e400 ms would overflow a float
        raise ConfigError("watchdog_ms", args.watchdog_ms, "whole milliseconds from 1 to 65535")
    params = BoardParams(axes=args.axes, watchdog_s=args.watchdog_ms / 1e3, link_path=args.link,
                         injections=parse_injections(args.inject))
    if args.firmware:
        from haptics.link.firmware_emulator import FirmwareEmulator as Board
    else:
        Board = BoardEmulator
    board = Board(config, rng=np.random.default_rng(args.seed), intent=sc.intent, params=params)
    stopped: list[int] = []

    def stop(signum: int, _frame: object) -> None:
        stopped.append(signum)

    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with RealtimeSession(rt) as session:
            for line in session.refusals():
                print(f"haptics: warning: {line}", file=sys.stderr)
            port = board.open()
            print(f"port: {port}", flush=True)
            logic = "firmware C core" if args.firmware else "Python"
            print(f"{sc.name} board ({logic}): {args.axes} axis, {board.info.period_us} us frames, "
                  f"watchdog {args.watchdog_ms} ms, "
                  f"pseudo-terminal {board.port}; Ctrl-C ends", file=sys.stderr, flush=True)
            counters = board.serve(lambda: bool(stopped))
    finally:
        board.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    print(json.dumps(counters), flush=True)
    return 0
