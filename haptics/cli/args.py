"""What the subcommands share: the parser that reports usage errors on one line, the argument
types, the output directory and the summaries an experiment writes and prints."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

from estimation.errors import ConfigError
from haptics.device.beliefs import parse_believe
from haptics.device.config import DeviceConfig, believing, from_preset, load_config
from haptics.device.presets import PRESETS
from haptics.device.timing import step_warning
from haptics.loop.realtime import RealtimeParams

__all__ = ["BELIEVE_HELP", "INCOMPLETE", "Parser", "VersionAction", "add_device_options", "add_realtime_options",
           "believe", "device_config", "has_display", "installed_version", "out_dir", "positive_float",
           "realtime_params", "report", "seed", "speeds", "warn_step", "written"]

#: Exit status of a command that went to its end but lost what it was asked for: a run's
#: recording, or a board that sent no frame (``haptics run``), an experiment's files (the disk
#: filled): what was lost is said, and the results are printed all the same.
INCOMPLETE = 3


class Parser(argparse.ArgumentParser):
    """argparse, with its usage errors on one line (``haptics: error: ...``, exit status 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"haptics: error: {message}\n")

    def _get_values(self, action: argparse.Action, arg_strings: list[str]) -> Any:
        # argparse before Python 3.12 drops a "--" given as an option's own value (--out=--) and
        # returns an empty list for it, of no type and past every check: it is the value given
        if action.option_strings and action.nargs is None and arg_strings == ["--"]:
            value = self._get_value(action, "--")
            self._check_value(action, value)
            return value
        return super()._get_values(action, arg_strings)


def installed_version() -> str:
    """The version of the installed ``haptics`` distribution, from its metadata."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("haptics")
    except PackageNotFoundError:  # the sources on sys.path, never installed
        return "unknown (not installed)"


class VersionAction(argparse.Action):
    """``--version``: print ``PROG X.Y.Z`` on stdout and exit 0. The version is read from the
    installed metadata only when the option is given, not each time the parser is built."""

    def __init__(self, option_strings: list[str], dest: str = argparse.SUPPRESS, default: str = argparse.SUPPRESS,
                 help: str | None = None) -> None:
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> NoReturn:
        sys.stdout.write(f"{parser.prog} {installed_version()}\n")
        parser.exit(0)


def seed(text: str) -> int:
    """A non-negative integer seed."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a non-negative integer")
    return value


def positive_float(text: str) -> float:
    """A positive finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number")
    return value


def speeds(text: str) -> tuple[float, ...]:
    """Comma-separated speeds, rev/s."""
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of speeds in rev/s") from None
    return values


def out_dir(path: Path) -> Path:
    """``path``, created if need be, for an experiment's figures and JSON, and a file created and
    removed in it: before the work, what can be known of whether its results can be written.

    Raises
    ------
    ConfigError
        (key ``out``) if it is not a directory, or cannot be created or written in.
    """
    try:
        if path.exists() and not path.is_dir():
            raise ConfigError("out", str(path), "a directory (this is a file, a device or a pipe)")
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as error:
        raise ConfigError("out", str(path), f"a directory that can be created and written in "
                                            f"({error.strerror or error})") from None
    return path


def written(out: Path, write: Callable[[], object]) -> ConfigError | None:
    """Call ``write``, which writes an experiment's files into ``out``; the error (key ``out``,
    naming the file) if one could not be written: a disk that filled during the work."""
    try:
        write()
    except OSError as error:
        name = Path(error.filename).name if error.filename else "a file"
        return ConfigError("out", str(out), f"a directory the results can be written to ({name}: "
                                            f"{error.strerror or error}); they are printed only")
    return None


def report(path: Path, summary: dict[str, Any], text: str, *, as_json: bool, lost: ConfigError | None = None) -> int:
    """Write ``summary`` to ``path`` as indented JSON, unless a file written before it was ``lost``
    (:func:`written`), then print it on one line (``as_json``) or ``text``; the exit status: 0, or
    :data:`INCOMPLETE` after the error's line on stderr if a file could not be written."""
    if lost is None:
        lost = written(path.parent, lambda: path.write_text(json.dumps(summary, indent=2) + "\n"))
    print(json.dumps(summary) if as_json else text, flush=True)
    if lost is not None:
        print(f"haptics: error: {lost}", file=sys.stderr)
        return INCOMPLETE
    return 0


#: The help of ``--believe``.
BELIEVE_HELP = ("the motor model the estimators believe, KEY=VALUE[,...]: KEY R, L, K or J (or "
                "resistance_ohm, inductance_H, torque_constant_NmA, inertia_kgm2), VALUE a value in SI units or "
                "a factor of the plant's, e.g. R=1.15x; after --preset and --config; repeatable")


def believe(text: str) -> dict[str, str | float]:
    """``--believe``'s ``KEY=VALUE[,...]`` (:func:`haptics.device.beliefs.parse_believe`)."""
    try:
        return parse_believe(text)
    except ConfigError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def add_device_options(parser: argparse.ArgumentParser, base: str) -> None:
    """Add ``--preset``, ``--config`` and ``--believe`` to ``parser``; ``base`` names the device
    they are laid over, for the help."""
    parser.add_argument("--preset", choices=PRESETS,
                        help=f"start from this named device; its sections replace {base}'s (default: none)")
    parser.add_argument("--config", type=Path,
                        help=f"device TOML file; its sections replace {base}'s, after --preset (default: none)")
    parser.add_argument("--believe", type=believe, action="append", metavar="KEY=VALUE", help=BELIEVE_HELP)


def device_config(args: argparse.Namespace, base: DeviceConfig | None = None, *, warn: bool = True) -> DeviceConfig:
    """The device of :func:`add_device_options`' options: ``base`` (default: the built-in device),
    the preset's sections laid over it, then the file's, then the beliefs (:func:`warn_step` told,
    unless ``warn`` is false: a caller that changes the device further warns itself)."""
    config = base or DeviceConfig()
    if args.preset is not None:
        config = from_preset(args.preset, config)
    if args.config is not None:
        config = load_config(args.config, base=config)
    for table in args.believe or ():
        config = believing(config, table)
    return warn_step(config) if warn else config


def warn_step(config: DeviceConfig) -> DeviceConfig:
    """``config``, after one warning line on stderr if its physics step is coarser than its motor's bound
    (:func:`haptics.device.timing.step_warning`)."""
    warning = step_warning(config)
    if warning:
        print(f"haptics: warning: {warning}", file=sys.stderr)
    return config


def add_realtime_options(parser: argparse.ArgumentParser, what: str) -> None:
    """Add the real-time settings of :class:`haptics.loop.realtime.RealtimeParams` to ``parser``;
    ``what`` says what they apply to, for the help."""
    parser.add_argument("--rt-priority", type=int, default=0, metavar="N",
                        help=f"{what} at real-time priority N (SCHED_FIFO, 1 to 99; needs the privilege); "
                             "0: normal scheduling (default)")
    parser.add_argument("--lock-memory", action="store_true",
                        help="lock the process's memory in RAM (mlockall), every page faulted in before the first "
                             "tick (needs RLIMIT_MEMLOCK or the privilege)")
    parser.add_argument("--cpu", type=int, metavar="N", help="pin the process to CPU N (default: any)")
    parser.add_argument("--rt-best-effort", action="store_true",
                        help="run with the real-time settings that could be applied instead of refusing the run")


def realtime_params(args: argparse.Namespace) -> RealtimeParams:
    """The real-time settings of :func:`add_realtime_options`' options."""
    return RealtimeParams(priority=args.rt_priority, lock_memory=args.lock_memory, cpu=args.cpu,
                          best_effort=args.rt_best_effort)


def has_display() -> bool:
    """Whether a viewer window can open here."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
