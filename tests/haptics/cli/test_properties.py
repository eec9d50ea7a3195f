"""Property tests of the command line against hostile inputs: every command's options and every
configuration key given values of every type and magnitude, each case ending with status 0 or 2
(130 when interrupted; 3, as documented, for an experiment whose files could not be written), an
error of one line, never a traceback, within its time and memory limits.

How each case runs: in a child forked from a server that imported the command line once
(``forkserver.py``), as ``python -m haptics ARGV`` would, in a fresh directory, limited to
:data:`MEMORY_BYTES` of address space, :data:`FILE_BYTES` a file and :data:`CASE_TIMEOUT_S` of
wall-clock time (killed with its process group past it); most cases take 20 to 100 ms, so a few
hundred of them cost what a few dozen fresh interpreters would.

What is generated:

- configuration keys: every key of the device's sections, of every estimator's table, of the
  believed model and of a variant, enumerated from the dataclasses (:func:`flat_config` of a
  device with a hand, the registered estimators), so a new field is covered without a change
  here; one to three of them at once, each given a string, a boolean, an integer or a float (signs,
  0, -0, subnormals, magnitudes up to 1e308 and integers far past 2^64, NaN and the infinities,
  the key's own value scaled by powers of ten), an array or a table; and whole sections replaced
  by a value, keys missing or unknown. The file is given as ``--config`` to a short command (a
  20 ms run of the wall, ``haptics config``, a velocity experiment of one held speed);
- valid extremes: two to four keys each given a value its own dataclass takes, at or near its
  bounds (:data:`EXTREMES`, found by trying each against the dataclass), so that what is left is
  what they derive together;
- options: every option and positional of every command, enumerated from the parser, each given
  hostile text on a short command of its own (:data:`BASES`): numbers in every spelling and
  magnitude, paths that cannot be read or written (a directory, ``/dev/full``, a FIFO, a
  dangling or looping link, a name too long, a directory no one may write), words, and the forms
  a structured option takes (a grid, a scheduler's address, injections, beliefs) with hostile
  numbers in them;
- Ctrl-C: SIGINT to a command's process group at any moment of its first 0.6 s, and to a fresh
  interpreter while the command line starts.

What is not: values that are valid and long, the benchmarks' domain (``benchmarks/``). A
duration, a hold, a rate, a grid's size or a worker count between 1 and 1e7 sizes the work and is
valid, so a command given one runs as long as it says: the strategies draw numbers of magnitude
at most 1, integers from -2 to 2, or magnitudes of 1e7 and more (past every bound). A motor at the
extremes of its ranges may take the auto step's 1000 physics steps a tick, valid and 50 times
slower than the default's 20: the valid extremes go to a 20-tick run, not to the velocity
experiment's 5 s of simulation. The options that start a viewer or serve forever (``--web``,
``--spawn``) are the web viewer's tests'. ``haptics emulate`` serves until interrupted: its cases
are sent SIGINT after :data:`SERVE_S`.

Reproducible and bounded: hypothesis runs derandomized, without its example database, a fixed
number of examples per test and command (:data:`CONFIG_EXAMPLES`, :data:`EXTREME_EXAMPLES`,
:data:`OPTION_EXAMPLES`, :data:`INTERRUPT_EXAMPLES`: 495 cases), plus the explicit examples of
the inputs that once ended in a traceback, a hang or an exhausted memory; the module takes 38 to
42 s on two cores (measured with ``--durations=0``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import re
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from forkserver import ForkServer, Outcome
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from estimation.errors import ConfigError
from estimation.registry import EstimatorParams, estimator_names, parameterised_names
from haptics.cli.main import parser
from haptics.device.beliefs import ModelBeliefs
from haptics.device.config import DeviceConfig, flat_config
from haptics.device.hand import HandParams
from haptics.scenarios.catalog import scenario

#: Each case's address space, bytes (the server's imports take about 0.4 GB of it).
MEMORY_BYTES = 4 << 30
#: Each case's largest file, bytes (its outputs, and its stdout and stderr).
FILE_BYTES = 64 << 20
#: Each case's wall-clock limit, s.
CASE_TIMEOUT_S = 20.0
#: How long a serving command (``emulate``) runs before its SIGINT, s.
SERVE_S = 1.0
#: Examples drawn per command by each property test, by what a case costs: 20 to 50 ms for a
#: run's or a configuration's, 0.5 to 1 s for a case that reads a recording (Rerun is imported in
#: the child: it starts threads, so the server cannot import it), an experiment's valid case
#: (figures included: 1.5 s for the velocity experiment's) or an emulator's (served 1 s).
CONFIG_EXAMPLES = {"run": 200, "config": 40, "velocity-experiment": 6}
EXTREME_EXAMPLES = {"run": 80}
OPTION_EXAMPLES = {"run": 60, "replay": 10, "config": 15, "velocity-experiment": 8, "zwidth": 40, "energy": 15,
                   "emulate": 8, "export": 5}

_REPRODUCIBLE = settings(derandomize=True, database=None, deadline=None,
                         suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

#: The short command each configuration file is given to, by command (the velocity experiment's
#: runs one variant unless the file gives its own).
CONFIG_COMMANDS = {"run": ("run", "wall", "--duration", "0.02"), "config": ("config",),
                   "velocity-experiment": ("velocity-experiment", "--speeds", "1", "--hold", "0.05", "--out", "out")}
#: The velocity experiment's one variant.
ONE_VARIANT = {"estimators": {"variants": {"encoder": {"estimator": "encoder"}}}}

#: A short valid command per subcommand: a case replaces or adds one of its options. ``{rrd}`` is a
#: recording of the wall, made once.
BASES: dict[str, tuple[str, ...]] = {
    "run": ("run", "wall", "--duration", "0.02"),
    "replay": ("replay", "{rrd}"),
    "config": ("config",),
    "velocity-experiment": ("velocity-experiment", "--speeds", "1", "--hold", "0.05", "--config", "{here}/one.toml",
                            "--out", "out"),
    "zwidth": ("zwidth", "--grid", "0.1:1:2,0:0.001:2", "--duration", "0.05", "--workers", "1", "--velocity",
               "encoder", "--out", "out"),
    "energy": ("energy", "--velocity", "encoder", "--duration", "0.05", "--out", "out"),
    "emulate": ("emulate", "wall"),
    "export": ("export", "{rrd}", "--to", "out.csv"),
}
#: Options left to other tests (module docstring).
_NOT_HERE = {"--web", "--spawn"}
#: Commands that serve until they are interrupted.
_SERVING = {"emulate"}


# ---------------------------------------------------------------------------------------------
# Values


_SPECIAL_FLOATS = (0.0, -0.0, math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -5e-324, 1e-300, 1e-9, 1e9,
                   1e21, 2.0**53, -1.0, 1.0, 0.5)
_SPECIAL_INTS = (0, 1, -1, 2, 2**31, 2**32, 2**53, 2**53 + 1, 2**63 - 1, -(2**63), 2**64, 10**9, 10**21, 10**100)
_WORDS = ("", " ", "auto", "inf", "-inf", "nan", "1x", "0x", "-1x", "1e308x", "nanx", "x", "current", "voltage",
          "RK4", "implicitfast", "end", "best", "encoder", "fused", "paper-bench", "re40", "true", "1e308", "\x00",
          "\u00e9", "\U0001f600", "a" * 300)


#: Magnitudes at or near the bounds of the keys' ranges, where values each valid give derived
#: quantities (time constants, LSBs, gains, reflected inertias) at their extremes.
_EDGES = (1e-30, 1e-12, 1e-9, 1e-6, 1e-5, 1e-4, 1e-3, 1e3, 1e4, 1e6, 1e8, 1e15, 1e18, 1e30)


def _scaled(base: object) -> st.SearchStrategy[float]:
    """``base`` (or 1) times a power of ten, either sign, from 1e-6 to 1e6 (mostly valid, unusual)
    or from 1e-30 to 1e30; or a magnitude of :data:`_EDGES`."""
    unit = abs(base) if isinstance(base, int | float) and not isinstance(base, bool) and base else 1.0
    sign = st.sampled_from((1.0, -1.0))
    return st.one_of(st.builds(lambda s, k: s * unit * 10.0**k, sign, st.integers(-6, 6)),
                     st.builds(lambda s, k: s * unit * 10.0**k, sign, st.integers(-30, 30)),
                     st.builds(lambda s, e: s * e, sign, st.sampled_from(_EDGES)))


_SCALARS = st.one_of(st.sampled_from(_SPECIAL_FLOATS), st.sampled_from(_SPECIAL_INTS), st.floats(),
                     st.integers(min_value=-(2**70), max_value=2**70), st.booleans(), st.sampled_from(_WORDS),
                     st.text(max_size=12))


def _value(base: object) -> st.SearchStrategy[object]:
    """A hostile TOML value for a key whose valid value is like ``base``."""
    return st.one_of(_SCALARS, _scaled(base),
                     st.lists(_SCALARS, max_size=3),
                     st.dictionaries(st.sampled_from(("a", "value", "x")), _SCALARS, max_size=2))


# ---------------------------------------------------------------------------------------------
# Configuration files


#: The default device, with a hand.
DEVICE = DeviceConfig(hand=HandParams())
#: Every key of a configuration and its default value: the device's sections, every estimator's
#: table and the believed model (:func:`flat_config`).
KEYS = flat_config(DEVICE)
#: The keys of a variant: its estimator, each parameter of any estimator, each believed constant.
VARIANT_KEYS = ("estimator", *sorted({k.split(".")[-1] for k in KEYS if k.startswith("estimators.")}))


def _toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key, ensure_ascii=False)


def _toml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    assert isinstance(value, dict)
    return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"


def to_toml(data: dict[str, Any], prefix: str = "") -> str:
    """``data`` (nested dicts) as TOML text: scalars first, then a table per dict."""
    lines = [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    text = "\n".join(lines) + "\n" if lines else ""
    for key, value in data.items():
        if isinstance(value, dict):
            name = f"{prefix}.{_toml_key(key)}" if prefix else _toml_key(key)
            text += f"\n[{name}]\n" + to_toml(value, name)
    return text


_WALL = flat_config(scenario("wall").device)
_SECTIONS = sorted({k.split(".")[0] for k in KEYS if not k.startswith("estimators.")})


def _section(name: str) -> dict[str, object]:
    """The wall's device's section ``name`` (the defaults' if it has none), complete: a section
    given must set every key."""
    source = _WALL if any(k.startswith(f"{name}.") for k in _WALL) else KEYS
    return {k.split(".", 1)[1]: v for k, v in source.items() if k.startswith(f"{name}.")}


@st.composite
def config_files(draw: st.DrawFn) -> dict[str, Any]:
    """A configuration with one to three hostile changes (module docstring)."""
    data: dict[str, Any] = {}
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(("key", "key", "key", "key", "variant", "section", "extra", "missing", "preset")))
        if kind == "key":
            key = draw(st.sampled_from(sorted(KEYS)))
            where, last = key.rsplit(".", 1)
            table = data
            for part in where.split("."):
                table = table.setdefault(part, {}) if isinstance(table.get(part, {}), dict) else {}
            if where in _SECTIONS and not table:
                table.update(_section(where))
            table[last] = draw(_value(KEYS[key]))
        elif kind == "variant":
            label = draw(st.one_of(st.sampled_from(("v", "current R+15%", "")), st.text(max_size=8)))
            variant = {"estimator": draw(st.one_of(st.sampled_from(estimator_names()), _SCALARS))}
            for key in draw(st.lists(st.sampled_from(VARIANT_KEYS), max_size=2)):
                variant[key] = draw(_value(1.0))
            if draw(st.booleans()):
                variant["model"] = {draw(st.sampled_from(("resistance_ohm", "inertia_kgm2", "R"))): draw(_value(1.0))}
            data.setdefault("estimators", {}).setdefault("variants", {})[label] = variant
        elif kind == "section":
            name = draw(st.sampled_from((*_SECTIONS, "estimators", "nosuch")))
            data[name] = draw(st.one_of(_SCALARS, st.lists(_SCALARS, max_size=2)))
        elif kind == "extra":
            name = draw(st.sampled_from(_SECTIONS))
            data[name] = {**_section(name), draw(st.text(min_size=1, max_size=8)): draw(_SCALARS)}
        elif kind == "missing":
            name = draw(st.sampled_from(_SECTIONS))
            section = _section(name)
            section.pop(draw(st.sampled_from(sorted(section))))
            data[name] = section
        else:
            data["preset"] = draw(st.one_of(st.sampled_from(("re40", "hapkit", "modern-board")), _SCALARS))
    return data


def _accepts(key: str, value: object) -> bool:
    """Whether the dataclass of ``key`` takes ``value``, its other fields at their defaults."""
    where, last = key.rsplit(".", 1)
    try:
        if where == "estimators.model":
            ModelBeliefs().replaced({last: value})
        elif where.startswith("estimators."):
            dataclasses.replace(EstimatorParams().of(where.split(".")[1]), **{last: value})
        else:
            dataclasses.replace(getattr(DEVICE, where), **{last: value})
    except ConfigError:
        return False
    return True


def _extremes(key: str) -> list[object]:
    """The values of :data:`_EDGES`, and the key's default times powers of ten, that the key's own
    dataclass takes: each valid, at or near its bounds."""
    base = KEYS[key]
    if isinstance(base, bool) or not isinstance(base, int | float):
        return []
    unit = abs(base) or 1.0
    magnitudes = {*_EDGES, *(unit * 10.0**k for k in range(-12, 13)), 0.0, 2.0**53}
    candidates = {s * m for m in magnitudes for s in (1.0, -1.0)}
    if isinstance(base, int):
        candidates = {int(c) for c in candidates if abs(c) < 2**63} | {2**k for k in range(64)}
    return sorted((c for c in candidates if _accepts(key, c)), key=abs)


#: Each numeric key's valid values at or near its bounds (:func:`_extremes`).
EXTREMES = {key: values for key in sorted(KEYS) if (values := _extremes(key))}


@st.composite
def valid_extremes(draw: st.DrawFn) -> dict[str, Any]:
    """Two to four keys, each given a value its dataclass takes, at or near its bounds: what is
    left to refuse or to run is what they derive together."""
    data: dict[str, Any] = {}
    for key in draw(st.lists(st.sampled_from(sorted(EXTREMES)), min_size=2, max_size=4, unique=True)):
        where, last = key.rsplit(".", 1)
        table = data
        for part in where.split("."):
            table = table.setdefault(part, {})
        if where in _SECTIONS and len(table) == 0:
            table.update(_section(where))
        table[last] = draw(st.sampled_from(EXTREMES[key]))
    return data


# ---------------------------------------------------------------------------------------------
# Option values


_NUMBER_WORDS = ("0", "-0", "0.0", "nan", "NaN", "inf", "-inf", "infinity", "1e308", "-1e308", "1e309", "5e-324",
                 "1e-300", "1e-9", "1e21", "9007199254740993", "1" + "0" * 400, "1" * 5000, "0x10", "1_000", " 1",
                 "1e", "", "+1", "\u0661", "1,2", "--1", "1.5.1")


def _number_text() -> st.SearchStrategy[str]:
    """A number as text, in every spelling and magnitude but the valid and long ones (module
    docstring): at most 1 in magnitude, -2 to 2, or 1e7 and more."""
    huge = st.builds(lambda sign, k: f"{sign}1e{k}", st.sampled_from(("", "-")), st.integers(7, 308))
    huge_int = st.builds(lambda sign, k: f"{sign}{10**k}", st.sampled_from(("", "-")), st.integers(7, 400))
    return st.one_of(st.sampled_from(_NUMBER_WORDS), st.floats(-1.0, 1.0).map(repr), st.integers(-2, 2).map(str),
                     huge, huge_int)


def _text() -> st.SearchStrategy[str]:
    # no NUL: an argument of a real command line cannot hold one
    return st.one_of(st.sampled_from([w for w in _WORDS if "\x00" not in w]),
                     st.text(alphabet=st.characters(blacklist_characters="\x00"), max_size=16), _number_text())


#: Paths that cannot be used as what they are given for, in a directory set up by the fixture:
#: ``{here}`` is that directory.
_PATHS = ("", ".", "/", "/dev/full", "/dev/null", "/dev/zero", "/proc/self", "/proc/self/status", "/sys",
          "/sys/out", "/nonexistent/out", "{here}/file.txt", "{here}/dir", "{here}/fifo", "{here}/dangling",
          "{here}/loop", "{here}/file.txt/out", "x" * 300, "\udcff", "-", "~")


def _path_text() -> st.SearchStrategy[str]:
    return st.one_of(st.sampled_from(_PATHS), st.text(alphabet="ab./-~", max_size=8))


def _joined(part: st.SearchStrategy[str], sep: str, max_size: int = 4) -> st.SearchStrategy[str]:
    return st.lists(part, min_size=1, max_size=max_size).map(sep.join)


#: The forms of the options whose value is structured; any other option gets numbers, words or
#: paths by its type.
_FORMS: dict[str, st.SearchStrategy[str]] = {
    "--grid": st.one_of(
        st.builds(lambda a, b, n, c, d, m: f"{a}:{b}:{n},{c}:{d}:{m}", *[_number_text()] * 6),
        st.builds(lambda n, m: f"0.1:1:{n},0:0.001:{m}", _number_text(), _number_text()), _text()),
    "--shadow": st.one_of(_joined(st.one_of(st.sampled_from((*estimator_names(), "all", "none")), _text()), ","),
                          _text()),
    "--device": st.one_of(st.sampled_from(("sim", "serial:", "serial:/nonexistent", "serial:/dev/null", "sim:x",
                                           "serial")), _text()),
    "--scheduler": st.one_of(st.builds(lambda h, p: f"tcp://{h}:{p}", st.sampled_from(("127.0.0.1", "[::1]", "",
                                                                                        "::", "[::")),
                                       st.sampled_from(("0", "1", "65536", "99999999999", "x", ""))), _text()),
    "--inject": _joined(st.builds(lambda k, t, s: f"{k}@{t}{s}", st.sampled_from(("corrupt", "drop", "stall",
                                                                                   "unplug", "x")),
                                  _number_text(), st.one_of(st.just(""), _number_text().map(":".__add__))), ","),
    "--believe": _joined(st.builds(lambda k, v: f"{k}={v}", st.sampled_from(("R", "L", "K", "J", "resistance_ohm",
                                                                            "x", "")),
                                   st.one_of(_number_text(), _number_text().map(lambda v: v + "x"))), ","),
    "--speeds": st.one_of(_joined(_number_text(), ","), st.just(",".join(["0.5"] * 100_000)), _text()),
}


def _actions(command: str) -> list[argparse.Action]:
    sub = next(a for a in parser()._actions if isinstance(a, argparse._SubParsersAction))
    return [a for a in sub.choices[command]._actions if not set(a.option_strings) & _NOT_HERE]


def _texts(command: str, action: argparse.Action) -> st.SearchStrategy[str]:
    name = (action.option_strings or [action.dest])[-1]
    if name in _FORMS:
        return _FORMS[name]
    if action.choices:
        return st.one_of(st.sampled_from(list(action.choices)), _text())
    if action.type is Path:
        return _path_text()
    if action.type is not None:
        return _number_text()
    return _text()


@st.composite
def option_cases(draw: st.DrawFn, command: str) -> tuple[str, ...]:
    """``command``'s short base with one of its options given hostile values (module docstring)."""
    base = list(BASES[command])
    action = draw(st.sampled_from(_actions(command)))
    if not action.option_strings:  # a positional: it replaces the base's
        position = [a.dest for a in _actions(command) if not a.option_strings].index(action.dest) + 1
        base[position] = draw(_texts(command, action))
        return tuple(base)
    option = action.option_strings[-1]
    if option in base:  # the base's value makes way for the hostile one
        at = base.index(option)
        end = at + 1
        while end < len(base) and not base[end].startswith("--"):
            end += 1
        del base[at:end]
    if action.nargs == 0:
        return (*base, *[option] * draw(st.integers(1, 2)))
    times = draw(st.integers(1, 2)) if isinstance(action, argparse._AppendAction) else 1
    for _ in range(times):
        count = draw(st.integers(1, 3)) if action.nargs == "+" else 1
        values = draw(st.lists(_texts(command, action), min_size=count, max_size=count))
        base += [option, *values] if all(not v.startswith("-") for v in values) \
            else [f"{option}={values[0]}", *values[1:]]
    return tuple(base)


# ---------------------------------------------------------------------------------------------
# The fork server and the checks


@pytest.fixture(scope="module")
def server() -> Iterator[ForkServer]:
    with ForkServer(memory_bytes=MEMORY_BYTES, file_size_bytes=FILE_BYTES) as s:
        yield s


@pytest.fixture(scope="module")
def here(server: ForkServer) -> Iterator[Path]:
    """The directory of :data:`_PATHS`' ``{here}``, and the wall's recording ``wall.rrd``."""
    with tempfile.TemporaryDirectory(prefix="haptics-properties-") as name:
        path = Path(name)
        (path / "file.txt").write_text("text\n")
        (path / "dir").mkdir()
        os.mkfifo(path / "fifo")
        (path / "dangling").symlink_to(path / "nonexistent")
        (path / "loop").symlink_to(path / "loop")
        (path / "one.toml").write_text(to_toml(ONE_VARIANT))
        made = server.run(["run", "wall", "--duration", "0.05", "--record", str(path / "wall.rrd")], cwd=path,
                          timeout_s=CASE_TIMEOUT_S)
        assert made.status == 0, made.stderr
        yield path


def _expand(argv: tuple[str, ...], here: Path) -> list[str]:
    return [a.replace("{here}", str(here)).replace("{rrd}", str(here / "wall.rrd")) for a in argv]


def run_case(server: ForkServer, here: Path, argv: list[str], *, statuses: tuple[int, ...] = (0, 2),
             file_size_bytes: int | None = None) -> Outcome:
    """Run ``haptics ARGV`` in a fresh directory and check it ended as a hostile input must."""
    serving = argv[0] in _SERVING
    with tempfile.TemporaryDirectory(dir=here) as cwd:
        outcome = server.run(argv, cwd=Path(cwd), timeout_s=CASE_TIMEOUT_S,
                             interrupt_after_s=SERVE_S if serving else None, file_size_bytes=file_size_bytes)
    check(outcome, argv, statuses)
    return outcome


def check(outcome: Outcome, argv: list[str], statuses: tuple[int, ...]) -> None:
    """No traceback, a status among ``statuses``, within the limits; an error (status 2) on the
    last line of stderr, the only error, of at most two lines with what precedes it, and of at most
    1000 characters unless it repeats an argument (argparse's errors show the text given)."""
    what = (f"haptics {shlex.join(argv)[:2000]}\n--- status {outcome.status} after {outcome.elapsed_s:.2f} s, "
            f"{outcome.max_rss_bytes / 1e6:.0f} MB\n--- stderr:\n{outcome.stderr[-3000:]}\n--- stdout:\n"
            f"{outcome.stdout[-1000:]}")
    assert not outcome.timed_out, f"past its {CASE_TIMEOUT_S} s:\n{what}"
    assert "Traceback" not in outcome.stderr and "Exception ignored" not in outcome.stderr, what
    assert outcome.status in statuses, what
    lines = [line for line in outcome.stderr.splitlines() if not line.startswith("haptics: warning: ")]
    if outcome.status == 2:
        errors = [line for line in lines if line.startswith("haptics: error: ")]
        assert len(errors) == 1 and lines[-1] == errors[0] and len(lines) <= 2, what
        assert len(errors[0]) <= 1000 or errors[0].startswith("haptics: error: argument "), what


def _config_case(server: ForkServer, here: Path, text: bytes, command: tuple[str, ...]) -> Outcome:
    path = here / "case.toml"
    path.write_bytes(text)
    return run_case(server, here, [*command, "--config", str(path)])


# ---------------------------------------------------------------------------------------------
# The properties


def with_one_variant(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` with :data:`ONE_VARIANT` where it gives no variants (and its estimators are a table)."""
    estimators = data.get("estimators", {})
    if not isinstance(estimators, dict) or "variants" in estimators:
        return data
    return {**data, "estimators": {**estimators, **ONE_VARIANT["estimators"]}}


def _one(key: str, value: object, **others: object) -> dict[str, Any]:
    """The wall's section of ``key`` with ``key`` (and the section's ``others``) changed."""
    section, last = key.split(".")
    return {section: {**_section(section), last: value, **others}}


#: The explicit configuration examples: the inputs that once overflowed, hung or exhausted memory.
CONFIG_CASES = (_one("motor.resistance_ohm", 1e308), _one("encoder.counts_per_rev", 1e21),
                _one("encoder.counts_per_rev", 10**21), _one("encoder.counts_per_rev", 2**53),
                _one("mechanism.transmission_ratio", 1e-300), _one("current_sensor.zero_V", 1e308),
                _one("current_sensor.oversampling", 10**9), _one("simulation.physics_step_s", 1e-9),
                _one("motor.resistance_ohm", 1e4, inductance_H=1e-9), _one("motor.resistance_ohm", "x" * 100_000),
                _one("motor.resistance_ohm", list(range(10_000))))


@pytest.mark.parametrize("command", sorted(CONFIG_EXAMPLES))
def test_every_configuration_key_takes_any_value_without_a_traceback(server, here, command):
    base = CONFIG_COMMANDS[command]

    @settings(_REPRODUCIBLE, max_examples=CONFIG_EXAMPLES[command])
    @given(data=config_files())
    def case(data: dict[str, Any]) -> None:
        given = with_one_variant(data) if command == "velocity-experiment" else data
        _config_case(server, here, to_toml(given).encode(), base)

    for data in CONFIG_CASES if command == "run" else ():
        case = example(data=data)(case)
    case()


@pytest.mark.parametrize("command", sorted(EXTREME_EXAMPLES))
def test_valid_extremes_together_run_or_are_refused_in_one_line(server, here, command):
    """Keys each within its bounds, at or near them, two to four at once: the quantities they derive
    together (time constants and the physics step, LSBs and codes, reflected inertias, a Kalman
    gain) stay finite, or are refused. The explicit examples: the longest windows (a least-squares
    table once built in O(N^2) fractions, 56 s at 10 000; an adaptive window's in O(N^3) bytes,
    which 10 000 made 260 GB), a 100 kHz tick (the fused filter has no steady gain there for
    every device) and the motor that asks the most physics steps a tick."""
    base = CONFIG_COMMANDS[command]

    @settings(_REPRODUCIBLE, max_examples=EXTREME_EXAMPLES[command])
    @given(data=valid_extremes())
    @example(data={"estimators": {"least-squares": {"window": 10_000, "degree": 2}}})
    @example(data={"estimators": {"foaw": {"window_max": 256, "fit": "best"}, "time-stamp": {"events": 10_000}}})
    @example(data={"simulation": {**_section("simulation"), "tick_s": 1e-5}})
    @example(data=_one("motor.resistance_ohm", 1e4, inductance_H=1e-9, rotor_inertia_kgm2=1e-12))
    def case(data: dict[str, Any]) -> None:
        given = with_one_variant(data) if command == "velocity-experiment" else data
        _config_case(server, here, to_toml(given).encode(), base)

    case()


@pytest.mark.parametrize("text", [
    b"\xff\xfe\x00binary", b"a = " + b"[" * 5000 + b"]" * 5000 + b"\n", b"a = " + b"1" * 5000 + b"\n",
    b"[motor]\nresistance_ohm = 1e400\n", "[motor]\nresistance_ohm = \"\U0001f600\"\n".encode("utf-16"),
], ids=["binary", "nested", "5000 digits", "1e400", "utf-16"])
def test_a_configuration_file_that_is_not_toml_is_one_line(server, here, text):
    _config_case(server, here, text, CONFIG_COMMANDS["run"])


def _option_examples(command: str) -> list[tuple[str, ...]]:
    """The explicit examples of ``command``: ``--duration 1e308`` if it takes it, huge speeds,
    holds and grids."""
    cases = []
    if any("--duration" in a.option_strings for a in _actions(command)):
        base = list(BASES[command])
        if "--duration" in base:
            del base[base.index("--duration"):base.index("--duration") + 2]
        cases.append((*base, "--duration", "1e308"))
    return cases + {
        "zwidth": [("zwidth", "--effects", "--duration", "1e308", "--workers", "1", "--out", "out"),
                   ("zwidth", "--grid", "0.1:1:1000000000,0:0.001:1000000000", "--workers", "1", "--out", "out"),
                   ("zwidth", "--grid", "1e-308:1e308:2,-1e308:1e308:2", "--duration", "0.05", "--workers", "1",
                    "--velocity", "encoder", "--out", "out"),
                   ("zwidth", "--validate", "--rate", "1e-300", "--workers", "1", "--out", "out"),
                   ("zwidth", "--validate", "--physical-damping", "1e308", "--workers", "1", "--out", "out")],
        "velocity-experiment": [("velocity-experiment", "--hold", "1e308", "--speeds", "1", "--out", "out"),
                                ("velocity-experiment", "--speeds", "1e308", "--hold", "0.05", "--out", "out"),
                                ("velocity-experiment", "--speeds", ",".join(["1"] * 100_000), "--hold", "0.05",
                                 "--out", "out")],
        "energy": [("energy", "--stiffness", "1e308", "--duration", "0.05", "--velocity", "encoder", "--out", "out")],
    }.get(command, [])


@pytest.mark.parametrize("command", sorted(OPTION_EXAMPLES))
def test_every_option_of_every_command_takes_any_value_without_a_traceback(server, here, command):

    @settings(_REPRODUCIBLE, max_examples=OPTION_EXAMPLES[command])
    @given(argv=option_cases(command))
    def case(argv: tuple[str, ...]) -> None:
        run_case(server, here, _expand(argv, here))

    for argv in _option_examples(command):
        case = example(argv=argv)(case)
    case()


def test_every_command_has_a_short_base():
    """A new subcommand is a failure here until :data:`BASES` gives it a short valid command."""
    sub = next(a for a in parser()._actions if isinstance(a, argparse._SubParsersAction))
    assert set(sub.choices) == set(BASES) == set(OPTION_EXAMPLES)


@pytest.mark.parametrize("command", sorted(BASES))
def test_each_base_is_short_and_valid(server, here, command):
    outcome = run_case(server, here, _expand(BASES[command], here), statuses=(0,))
    assert outcome.elapsed_s < 5.0, outcome.elapsed_s


# ---------------------------------------------------------------------------------------------
# Outputs that cannot be written, and interruptions


@pytest.mark.parametrize("out", ["/dev/full", "/proc/self", "/sys", "/sys/out", "{here}/file.txt"])
@pytest.mark.parametrize("command", ["velocity-experiment", "zwidth", "energy"])
def test_an_output_directory_that_cannot_be_written_is_refused_before_the_work(server, here, command, out):
    argv = [a if a != "out" else out for a in _expand(BASES[command], here)]
    argv = _expand(tuple(argv), here)
    outcome = run_case(server, here, argv, statuses=(2,))
    assert "out = " in outcome.stderr
    assert outcome.elapsed_s < 1.0  # refused before the runs (the base takes longer)


@pytest.mark.parametrize("command", ["velocity-experiment", "zwidth", "energy"])
def test_an_output_that_fails_while_written_is_one_line_and_the_results_are_printed(server, here, command):
    """A file size limit of 20 kB (a figure is larger) stands for a disk that fills during the work."""
    outcome = run_case(server, here, _expand(BASES[command], here), statuses=(3,), file_size_bytes=20_000)
    assert "out = " in outcome.stderr.splitlines()[-1]
    assert outcome.stdout.strip()  # the results, not lost


@pytest.fixture(scope="module")
def interpreter_start_s() -> float:
    """How long a fresh interpreter takes to start and import ``haptics.cli.main``, s: before that,
    a SIGINT interrupts Python's own start (its ``site``, ``runpy``), which prints its traceback
    whatever the program; measured, as a loaded machine starts slower."""
    started = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import haptics.cli.main"], check=True, timeout=60)
    return time.perf_counter() - started


@pytest.mark.parametrize("after_s", [0.1, 0.3, 0.6])
def test_ctrl_c_during_start_up_is_one_line_and_status_130(interpreter_start_s, after_s):
    """SIGINT while the command line imports what it needs (MuJoCo's compiled modules among them),
    loads the plug-ins and builds its parser (about a second), or once the run has begun (it
    stops, and prints its summary). The status is 130, or death by SIGINT (-2 here; 130 to a
    shell): the interpreter re-raises SIGINT at exit if a KeyboardInterrupt ever crossed the
    evaluation of code run from C, as an extension module's initialisation may."""
    proc = subprocess.Popen([sys.executable, "-m", "haptics", "run", "wall", "--duration", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(interpreter_start_s + after_s)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert "Traceback" not in err, err
    assert proc.returncode in (130, -signal.SIGINT), err
    assert err.strip().splitlines() in ([], ["haptics: interrupted"]), err


#: Commands that run for seconds, interrupted within their first :data:`INTERRUPT_WITHIN_S`.
INTERRUPTED = {"run": ("run", "wall", "--duration", "60"),
               "velocity-experiment": ("velocity-experiment", "--out", "out"),
               "zwidth": ("zwidth", "--grid", "0.1:1:4,0:0.001:4", "--workers", "2", "--velocity", "encoder", "--out",
                          "out"),
               "energy": ("energy", "--out", "out")}
INTERRUPT_WITHIN_S = 0.6
INTERRUPT_EXAMPLES = 8


@settings(_REPRODUCIBLE, max_examples=INTERRUPT_EXAMPLES)
@given(command=st.sampled_from(sorted(INTERRUPTED)), delay_s=st.floats(0.0, INTERRUPT_WITHIN_S))
@example(command="zwidth", delay_s=0.0)
def test_ctrl_c_at_any_moment_of_a_command_is_status_130_and_no_traceback(server, here, command, delay_s):
    """SIGINT to the process group, as a terminal's Ctrl-C: while the command starts, builds its
    parser, starts its pool, runs; ``haptics run`` stops its loop and prints its summary, the
    others print ``haptics: interrupted``, and nothing else is said."""
    argv = list(INTERRUPTED[command])
    with tempfile.TemporaryDirectory(dir=here) as cwd:
        outcome = server.run(argv, cwd=Path(cwd), timeout_s=CASE_TIMEOUT_S, interrupt_after_s=delay_s)
    check(outcome, argv, (130,))
    said = [line for line in outcome.stderr.splitlines() if not line.startswith("haptics: warning: ")]
    assert said in ([], ["haptics: interrupted"]), outcome.stderr


#: A sweep of 4 points on 3 workers: its last point runs while two workers wait for work.
SWEEP = ("zwidth", "--grid", "0.1:1:2,0:0.001:2", "--workers", "3", "--velocity", "encoder", "--out", "out")


def test_ctrl_c_during_a_sweep_is_one_line_from_the_command_and_none_from_its_workers(server, here):
    """SIGINT to the process group, as a terminal's Ctrl-C, at 20 to 95 % of the sweep's time: its
    workers get it too, busy or waiting for a point. The sweep stops at once, without waiting for
    its points, in one line; a waiting worker once died of it with a traceback, holding the pool's
    lock, and the sweep hung."""
    whole = run_case(server, here, list(SWEEP), statuses=(0,)).elapsed_s
    for fraction in (0.2, 0.4, 0.55, 0.7, 0.85, 0.95):
        with tempfile.TemporaryDirectory(dir=here) as cwd:
            outcome = server.run(list(SWEEP), cwd=Path(cwd), timeout_s=CASE_TIMEOUT_S,
                                 interrupt_after_s=fraction * whole)
        check(outcome, list(SWEEP), (130, 0))  # 0: it was done first
        if outcome.status == 130:
            assert outcome.stderr.strip().splitlines() == ["haptics: interrupted"], outcome.stderr
            assert outcome.elapsed_s < fraction * whole + 0.5, (fraction, whole, outcome.elapsed_s)


def test_the_configuration_keys_are_enumerated_from_the_dataclasses():
    """A field added to a section's dataclass or to an estimator's parameters is a key here."""
    assert "motor.resistance_ohm" in KEYS and "hand.stiffness_Nm_rad" in KEYS
    assert {k.split(".")[1] for k in KEYS if k.startswith("estimators.") and ".model." not in k} \
        == set(parameterised_names())
    for section in ("motor", "driver", "encoder", "current_sensor", "voltage_sensor", "mechanism", "hand",
                    "simulation"):
        params = getattr(DEVICE, section)
        assert {f"{section}.{f.name}" for f in dataclasses.fields(params)} <= set(KEYS)
