"""Reading a recording back: its properties, signals, raw samples and contact events, and
re-estimating the run offline with any registered estimator.

A rotary recording (:data:`haptics.record.layouts.ROTARY`) and a planar one
(:data:`haptics.record.layouts.PLANAR`, two axes, each with its raw samples and speeds) are
read alike; which one a file holds, its per-axis sample entities say.

Each block of a recording carries its integrity check (:mod:`haptics.record.recorder`), which
the reading recomputes: a block whose values, ticks or events differ from those the recorder
sent raises :class:`ReplayError` naming the file, the block's ticks and the entity; so do
properties that differ from their check. Rows and events past the last checked block (the tail
of a file whose writer was killed) are left out. A recording written before the recorder
checked its blocks has no checks: it is read unverified (:attr:`Recording.verified` false), and
a command says so.

A file that is not a Rerun recording, is corrupt or truncated, lacks what a replay reads (a
property's key, an event's value), or was not written by ``haptics run --record`` raises
:class:`ReplayError`, whose message is one line.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from estimation import EstimatorSetup, SampleBlock, make_estimator
from estimation.errors import ConfigError, HapticsError
from haptics.device.config import believing, device_from_properties, estimators_from_properties
from haptics.loop.safety import Fault
from haptics.record.layouts import PLANAR, ROTARY, SCENE_SIGNALS, Layout, blueprint, planar_blueprint
from haptics.record.recorder import (
    APPLICATION_ID,
    CHECKED_PROPERTIES,
    INTEGRITY,
    block_crc,
    read_sidecar,
    rows_crc,
    sidecar_path,
)

if TYPE_CHECKING:
    import rerun.blueprint as rrb

__all__ = ["Recording", "ReplayError", "format_events", "read_recording", "reestimate"]


class ReplayError(HapticsError):
    """A recording that cannot be replayed; the message says why, in one line."""


@dataclass
class Recording:
    """A recording read back: ``signals[entity]`` is ``(ticks, values)`` with one row per tick;
    ``layout`` names its per-tick entities (rotary or planar); a planar recording's 2-D entities
    are ``plane[entity]``, ``(ticks, positions)``: ``ticks`` ``None`` for a static one, the
    positions (m) of shape ``(rows, points, 2)`` for points, ``(rows, strips, points, 2)`` for
    line strips. ``verified``: every block read passed its integrity check (false for a file
    written without checks)."""

    path: Path
    config: dict[str, Any]
    setup: dict[str, Any]
    run: dict[str, Any]
    signals: dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]]
    events: list[dict[str, Any]]
    faults: list[dict[str, Any]]
    salvaged: bool = False
    verified: bool = True
    layout: Layout = ROTARY
    plane: dict[str, tuple[NDArray[np.int64] | None, NDArray[np.float64]]] = field(default_factory=dict)

    @property
    def estimators(self) -> list[str]:
        """The estimators that ran live, the source first."""
        return self.run["estimators"].split(",")

    @property
    def axes(self) -> int:
        """The device's motors: 1 rotary, 2 planar."""
        return len(self.layout.samples)

    @property
    def ticks(self) -> int:
        return int(self.signals[self.layout.samples[0]][0].shape[0])

    def estimator_setup(self) -> EstimatorSetup:
        """What the live estimators believed."""
        s = dict(self.setup)
        s["counts_per_rev"] = int(s["counts_per_rev"])
        return EstimatorSetup(**s)

    def samples(self, axis: int = 0) -> SampleBlock:
        """The raw samples of motor ``axis``, for offline estimation."""
        values = self.signals[self.layout.samples[axis]][1]
        return SampleBlock(t_s=values[:, 0].copy(), counts=values[:, 1].astype(np.int64),
                           current_A=values[:, 2].copy(), voltage_V=values[:, 3].copy(),
                           edge_t_s=values[:, 4].copy())

    def faulty_samples(self) -> NDArray[np.bool_]:
        """The ticks whose sample the loop refused (its estimators were reset there)."""
        code = self._fault_codes()
        return (code != Fault.NONE) & (code != Fault.NON_FINITE_COMMAND) & (code != Fault.LATE_SAMPLE)

    def held_samples(self) -> NDArray[np.bool_]:
        """The ticks the loop held through a late sample (its estimators kept their state)."""
        return self._fault_codes() == Fault.LATE_SAMPLE

    def _fault_codes(self) -> NDArray[np.float64]:
        return self.signals["signals/state"][1][:, self.layout.signals["signals/state"].index("fault")]

    def speed(self, name: str, axis: int = 0) -> NDArray[np.float64]:
        """A recorded speed of joint ``axis`` (the handle's, rotary): ``"true"`` or an estimator
        that ran live."""
        column = 0 if name == "true" else 1 + self.estimators.index(name)
        return self.signals[self.layout.speeds[axis]][1][:, column]

    def warnings(self, shown: str | Path) -> list[str]:
        """What a command says of the recording read, ``shown`` its path: torn by a kill
        (:attr:`salvaged`), written without integrity checks (not :attr:`verified`)."""
        said = []
        if self.salvaged:
            said.append(f"{shown} ends in a block torn by a kill; read up to tick {self.ticks}, "
                        "its last completed block")
        if not self.verified:
            said.append(f"{shown} has no integrity checks (written by an earlier haptics): read unverified")
        return said

    @property
    def scene_plots(self) -> list[tuple[str, str]]:
        """The scene's own plots in it (``signals/scene/PLOT``): ``(entity, name)`` each, the
        name the entity's last part (``yaw_rate_rad_s``)."""
        prefix = f"{SCENE_SIGNALS}/"
        return [(e, e[len(prefix):]) for e in self.signals if e.startswith(prefix)]

    def blueprint(self, ticks: tuple[int, int] | None = None) -> rrb.Blueprint:
        """The viewer's layout for this recording, with ``ticks`` selected."""
        return planar_blueprint(ticks) if self.layout is PLANAR else blueprint(ticks, scene=self.scene_plots)


#: The 2-D positions a planar recording's entities carry.
_SHAPES = {"Points2D:positions", "LineStrips2D:strips"}


def _python(value: Any) -> Any:
    """A recorded value: AnyValues are stored as one-element batches."""
    if isinstance(value, list) and len(value) == 1:
        value = value[0]
    return value.item() if hasattr(value, "item") else value


def _one_row(batch: Any) -> dict[str, Any]:
    return {name: _python(batch.column(name)[0].as_py()) for name in batch.schema.names
            if not name.startswith("rerun.") and name not in ("tick", "time")}


def read_recording(path: str | Path) -> Recording:
    """Read a ``haptics run --record`` file (see the module docstring).

    A file whose last block was torn by a kill while it was being written is read up to its
    last completed block, as its sidecar ``FILE.rrd.flushed`` names it (a sidecar that is not a
    regular file is ignored, never opened); :attr:`Recording.salvaged` then says so.

    Raises
    ------
    ReplayError
        In one line naming the file (and the sidecar, when its prefix does not read either).
    """
    path = Path(path)
    try:
        if path.exists() and not path.is_file():
            raise ReplayError(f"{path}: not a recording file (a directory, a device or a pipe)")
        if not path.is_file():
            raise ReplayError(f"{path}: no such file")
    except OSError as error:  # a name too long for the file system, a loop of links
        raise ReplayError(f"{path}: not a path the file system takes ({error.strerror})") from None
    flushed = read_sidecar(path)
    try:
        return _read(path, path)
    except ReplayError:
        if flushed is None or not 0 < flushed[0] <= path.stat().st_size:
            raise
    size = flushed[0]
    with tempfile.TemporaryDirectory() as folder:
        prefix = Path(folder) / path.name
        with path.open("rb") as src:
            prefix.write_bytes(src.read(size))
        try:
            recording = _read(prefix, path)
        except ReplayError as error:
            why = str(error).removeprefix(f"{path}: ")
            raise ReplayError(f"{path}: does not read whole, nor do the {size} bytes its sidecar {sidecar_path(path)} "
                              f"names: {why}") from None
    recording.path = path
    recording.salvaged = True
    return recording


#: What a replay reads of a recording's properties: per property, its keys and whether each is
#: a number (else a string).
_NEEDED: dict[str, dict[str, bool]] = {
    "config": {"simulation.tick_s": True, "mechanism.transmission_ratio": True},
    "estimator_setup": {f.name: True for f in dataclasses.fields(EstimatorSetup)},
    "run": {"scene": False, "velocity": False, "estimators": False},
}
#: What a replay and an export read of each contact event (a planar one's too).
_CONTACT_KEYS = ("index", "onset_tick", "release_tick", "duration_s", "peak_torque_Nm", "max_depth_rad", "energy_in_J",
                 "energy_out_J", "pc_active_ticks")
_PLANAR_CONTACT_KEYS = ("peak_force_N", "max_stretch_m")


def _read(path: Path, shown: Path) -> Recording:
    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            reader = RrdReader(path)
            stores = reader.recordings()
        except Exception as error:  # the reader's errors are RuntimeError, their text one line
            raise ReplayError(f"{shown}: not a readable Rerun recording ({_first_line(error, path, shown)})") from None
        if not any(s.application_id == APPLICATION_ID for s in stores):
            found = ", ".join(sorted({s.application_id for s in stores})) or "none"
            raise ReplayError(f"{shown}: not a haptics recording (application {found})")
        parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
        shapes: dict[str, list[tuple[np.ndarray | None, np.ndarray]]] = {}
        properties: dict[str, dict[str, Any]] = {name: {} for name in (*_NEEDED, "integrity")}
        blocks: list[dict[str, Any]] = []
        events: list[dict[str, Any]] = []
        faults: list[dict[str, Any]] = []
        try:
            for chunk in reader.stream():
                entity = chunk.entity_path.lstrip("/")
                batch = chunk.to_record_batch()
                name = entity.removeprefix("__properties/")
                if name != entity and name in properties:
                    properties[name].update(_one_row(batch))
                elif entity == INTEGRITY:
                    blocks.extend(batch.to_pylist())
                elif entity in ("events/contacts", "events/faults"):
                    # a contact's values hold its ticks; a fault's tick is its row's on the tick timeline
                    contact = entity == "events/contacts"
                    dropped = ("time", "TextLog:text", "TextLog:level") + (("tick",) if contact else ())
                    (events if contact else faults).extend(
                        {k: _python(v) for k, v in row.items() if not k.startswith("rerun.") and k not in dropped}
                        for row in batch.to_pylist())
                elif "Scalars:scalars" in batch.schema.names and "tick" in batch.schema.names:
                    ticks = batch.column("tick").to_numpy()
                    values = batch.column("Scalars:scalars")
                    width = len(values[0].as_py()) if len(values) else 0
                    parts.setdefault(entity, []).append(
                        (ticks, values.flatten().to_numpy(zero_copy_only=False).reshape(-1, width)))
                elif entity.startswith("plane/") and (_SHAPES & set(batch.schema.names)):
                    [column] = _SHAPES & set(batch.schema.names)
                    ticks = None if chunk.is_static else batch.column("tick").to_numpy()
                    shapes.setdefault(entity, []).append(
                        (ticks, np.array(batch.column(column).to_pylist(), dtype=np.float64)))
        except Exception as error:
            raise ReplayError(f"{shown}: corrupt, or not a haptics run recording "
                              f"({_first_line(error, path, shown)})") from None
    config, setup, run = properties["config"], properties["estimator_setup"], properties["run"]
    layout = PLANAR if PLANAR.samples[0] in parts else ROTARY
    if not (config or setup or run) or layout.samples[0] not in parts:
        raise ReplayError(f"{shown}: not a haptics run recording (no configuration or samples in it)")
    _check_properties(shown, config=config, estimator_setup=setup, run=run)
    _check_events(shown, events, _CONTACT_KEYS + (_PLANAR_CONTACT_KEYS if layout is PLANAR else ()))
    signals = {entity: _in_order(pieces) for entity, pieces in parts.items()}
    plane = {entity: (None, pieces[0][1]) if pieces[0][0] is None else _in_order(pieces)  # static: logged once
             for entity, pieces in shapes.items()}
    events.sort(key=lambda e: e["index"])  # as they were sent
    faults.sort(key=lambda f: f["tick"])
    verified = bool(properties["integrity"] or blocks)
    if verified:
        _verify_properties(properties, shown)
        checked, counted = _verify(blocks, {**signals, **plane}, {"events/contacts": events, "events/faults": faults},
                                   shown)
        signals = {entity: _before(rows, checked) for entity, rows in signals.items()}
        events, faults = events[:counted["events/contacts"]], faults[:counted["events/faults"]]
    # a kill between the parts of a block leaves some entities a block ahead of others: keep the
    # ticks that every per-tick signal has
    per_tick = [e for e in layout.per_tick if e in signals]
    if len(per_tick) < len(layout.per_tick) or not min(signals[e][0].shape[0] for e in per_tick):
        raise ReplayError(f"{shown}: not a haptics run recording, or killed before its first block")
    common = min(signals[e][0].shape[0] for e in per_tick)
    signals = {entity: _before(rows, common) for entity, rows in signals.items()}
    plane = {entity: rows if rows[0] is None else _before(rows, common) for entity, rows in plane.items()}
    _check_signals(shown, signals, layout, run)
    events = [e for e in events if e["onset_tick"] < common]
    faults = [f for f in faults if f["tick"] < common]
    recording = Recording(shown, config, setup, run, signals, events, faults, verified=verified, layout=layout,
                          plane=plane)
    try:
        recording.estimator_setup()
    except ConfigError as error:
        raise ReplayError(f"{shown}: its estimator_setup property is not one an estimator can use: {error}") from None
    return recording


def _in_order(pieces: list[tuple[Any, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """An entity's chunks as one ``(ticks, values)``, by tick."""
    ticks = np.concatenate([t for t, _ in pieces])
    order = np.argsort(ticks, kind="stable")
    return ticks[order], np.concatenate([v for _, v in pieces])[order]


def _before(rows: tuple[np.ndarray, np.ndarray], end: int) -> tuple[np.ndarray, np.ndarray]:
    """An entity's rows at ticks before ``end``."""
    ticks, values = rows
    n = int(np.searchsorted(ticks, end))
    return ticks[:n], values[:n]


def _verify_properties(properties: Mapping[str, Mapping[str, Any]], shown: Path) -> None:
    """Recompute the check of the properties a replay reads (the ``integrity`` property's).

    Raises
    ------
    ReplayError
        If they differ from it.
    """
    recorded = properties["integrity"].get("properties_crc32")
    got = rows_crc(properties[name] for name in CHECKED_PROPERTIES)
    if got != recorded:
        said = f"{recorded:08x}" if isinstance(recorded, int) else "none"
        raise ReplayError(f"{shown}: its properties {', '.join(CHECKED_PROPERTIES)} fail their integrity check "
                          f"(CRC-32 {got:08x}, recorded {said}): the file is corrupt")


def _verify(blocks: list[dict[str, Any]], columns: Mapping[str, tuple[np.ndarray | None, np.ndarray]],
            events: Mapping[str, list[dict[str, Any]]], shown: Path) -> tuple[int, dict[str, int]]:
    """Recompute every block's integrity check (``integrity/blocks``) from what was read: the
    per-tick ``columns`` (``(ticks, values)`` by entity, the 2-D positions among them) and the
    ``events`` by entity, each in the order they were sent. Returns the end tick of the last
    block (the ticks before it are checked) and the events of each entity checked (the first
    ones).

    Raises
    ------
    ReplayError
        If a block's check differs from the one recorded, names an entity the file does not
        hold, or the blocks do not follow one another from tick 0.
    """
    try:
        checks = sorted(((int(_python(row["first_tick"])), int(_python(row["end_tick"])),
                          [str(e) for e in row["entities"]], [int(n) for n in row["rows"]],
                          [int(c) for c in row["crc32"]]) for row in blocks), key=lambda check: check[0])
    except (KeyError, TypeError, ValueError) as error:
        raise ReplayError(f"{shown}: corrupt: a row of {INTEGRITY} is malformed ({type(error).__name__}: "
                          f"{error})") from None
    end = 0
    counted = dict.fromkeys(events, 0)
    for first, stop, entities, rows, crcs in checks:
        block = f"the block of ticks {first} to {stop - 1}"
        if first != end or not len(entities) == len(rows) == len(crcs):
            raise ReplayError(f"{shown}: corrupt: {block} does not follow the one before it (ending at tick {end}), "
                              "or its check is malformed")
        for entity, n, crc in zip(entities, rows, crcs, strict=True):
            if entity in events:
                a = counted[entity]
                got, found = rows_crc(events[entity][a:a + n]), len(events[entity][a:a + n])
                counted[entity] += n
            elif entity in columns and columns[entity][0] is not None:
                ticks, values = columns[entity]
                i, j = np.searchsorted(ticks, [first, stop])
                # scalars (rows, series) as float64; 2-D points (rows, points, 2) stored as float32, read
                # back exactly as float64
                got = block_crc(ticks[i:j], values[i:j] if values.ndim == 2 else values[i:j].astype(np.float32))
                found = j - i
            else:
                raise ReplayError(f"{shown}: {block} fails its integrity check: {entity} is not in the file")
            if got != crc or found != n:
                raise ReplayError(f"{shown}: {block} fails its integrity check in {entity}: the file is corrupt "
                                  f"(CRC-32 {got:08x} of {found} rows, recorded {crc:08x} of {n})")
        end = stop
    return end, counted


def _check_properties(shown: Path, **tables: Mapping[str, Any]) -> None:
    """Raise :class:`ReplayError` naming each key a replay reads that a property lacks, or one whose
    value is not of its kind."""
    missing = [f"{name}.{key}" for name, table in tables.items() for key in _NEEDED[name] if key not in table]
    if missing:
        raise ReplayError(f"{shown}: not a complete haptics run recording (no {', '.join(missing)} in it)")
    for name, table in tables.items():
        for key, number in _NEEDED[name].items():
            value = table[key]
            if number and not (_is_number(value) and math.isfinite(value)):
                raise ReplayError(f"{shown}: its property {name}.{key} is {value!r}, expected a finite number")
            if not number and not (isinstance(value, str) and value):
                raise ReplayError(f"{shown}: its property {name}.{key} is {value!r}, expected a non-empty string")


def _check_signals(shown: Path, signals: Mapping[str, tuple[np.ndarray, np.ndarray]], layout: Layout,
                   run: Mapping[str, Any]) -> None:
    """Raise :class:`ReplayError` unless the samples and the state carry their layout's series,
    and each speed entity the true speed and one per estimator the ``run`` property names."""
    estimators = len(run["estimators"].split(","))
    widths = {**{e: (len(layout.signals[e]), "its layout's") for e in (*layout.samples, "signals/state")},
              **{e: (1 + estimators, f"the true speed and the run's {estimators} estimators'") for e in layout.speeds}}
    for entity, (width, what) in widths.items():
        found = signals[entity][1].shape[1]
        if found != width:
            raise ReplayError(f"{shown}: {entity} carries {found} series, expected {width} ({what})")


def _check_events(shown: Path, events: list[dict[str, Any]], keys: tuple[str, ...]) -> None:
    """Raise :class:`ReplayError` naming a contact event that lacks a value a replay reads, or
    whose value there is not a number."""
    for number, event in enumerate(events):
        missing = [key for key in keys if key not in event]
        if missing:
            raise ReplayError(f"{shown}: contact event {event.get('index', number)} has no {', '.join(missing)}")
        for key in keys:
            if not _is_number(event[key]):
                raise ReplayError(f"{shown}: contact event {event['index']}'s {key} is {event[key]!r}, expected a "
                                  "number")


def _is_number(value: Any) -> bool:
    """An int or a float (NaN and infinities too), not a bool."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def _first_line(error: BaseException, path: Path, shown: Path) -> str:
    """An error's first line, naming ``shown`` where it names ``path`` (a temporary copy)."""
    text = str(error).strip().splitlines()
    return (text[0] if text else type(error).__name__).replace(str(path), str(shown))


def reestimate(recording: Recording, name: str, believe: Sequence[Mapping[str, Any]] = ()) -> dict[str, Any]:
    """Run estimator ``name`` offline on the recorded samples of every axis, with the run's
    parameters for it (the recorded ``estimators.NAME.KEY``, defaults where a recording has
    none) and the run's beliefs (the recorded ``estimator_setup``), or, given ``believe``
    (tables of :meth:`~haptics.device.beliefs.ModelBeliefs.replaced`, applied in turn), the run's
    beliefs with those in their place, a factor being of the recorded plant's; its error per
    contact event, and the set-up it believed (``setup``).

    Returns the estimator's rms error against the recorded true speed during each contact (over
    both axes of a planar recording), beside the encoder difference's (run offline too), and,
    when ``name`` ran live, the largest difference between its live and offline estimates on
    any axis (0: the loop's live estimate is exact). Ticks the loop refused as faulty or held
    through are treated as the loop treated them (reset and 0; not updated, the last estimate); a
    planar loop refuses both axes' samples together.
    """
    setup = recording.estimator_setup()
    if believe:
        device = device_from_properties(recording.config)
        for table in believe:
            device = believing(device, dict(table))
        setup = device.estimator_setup()
    params = estimators_from_properties(recording.config)
    ratio = recording.config["mechanism.transmission_ratio"]
    faulty, held = recording.faulty_samples(), recording.held_samples()
    axes = range(recording.axes)

    def offline_speeds(estimator: str) -> list[NDArray[np.float64]]:
        return [make_estimator(estimator, setup, params.of(estimator)).estimate(recording.samples(axis), faulty=faulty,
                                                                                held=held) / ratio for axis in axes]

    offline, encoder = offline_speeds(name), offline_speeds("encoder")
    truth = [recording.speed("true", axis) for axis in axes]

    def rms(estimate: list[NDArray[np.float64]], window: slice) -> float:
        err = np.concatenate([estimate[axis][window] - truth[axis][window] for axis in axes])
        return float(np.sqrt(np.nanmean(err ** 2)))

    per_event = []
    for event in recording.events:
        a = event["onset_tick"]
        b = event["release_tick"] if event["release_tick"] >= 0 else recording.ticks
        window = slice(a, max(b, a + 1))
        per_event.append({"index": event["index"], "rms_error_rad_s": rms(offline, window),
                          "encoder_rms_error_rad_s": rms(encoder, window)})
    result: dict[str, Any] = {"estimator": name, "setup": dataclasses.asdict(setup), "events": per_event}
    if name in recording.estimators:
        result["max_abs_difference_from_live_rad_s"] = max(
            float(np.abs(offline[axis] - recording.speed(name, axis)).max()) for axis in axes)
    return result


def format_events(recording: Recording, offline: dict[str, Any] | None = None) -> str:
    """The contact events as a table (a planar recording's with the plane's peak force and
    stretch), with an offline re-estimation's errors if given."""
    run = recording.run
    planar = recording.layout is PLANAR
    lines = [f"{recording.path}: {run['scene']}, {recording.ticks} ticks, velocity {run['velocity']}, "
             f"{len(recording.events)} contact events, {len(recording.faults)} faults"]
    plane_head = f"{'peak N':>7} {'stretch mm':>10} " if planar else ""
    lines.append(f"{'event':>5} {'onset tick':>10} {'time s':>7} {'dur s':>6} {plane_head}{'peak mN m':>9} "
                 f"{'depth mrad':>10} {'in mJ':>7} {'out mJ':>7} {'pc ticks':>8}  rms error of {run['velocity']} rad/s")
    dt = recording.config["simulation.tick_s"]
    for e in recording.events:
        err = e.get(f"error_rms.{run['velocity']}")
        plane = f"{e['peak_force_N']:>7.3f} {e['max_stretch_m'] * 1e3:>10.2f} " if planar else ""
        lines.append(f"{e['index']:>5} {e['onset_tick']:>10} {e['onset_tick'] * dt:>7.3f} {e['duration_s']:>6.3f} "
                     f"{plane}{e['peak_torque_Nm'] * 1e3:>9.2f} {e['max_depth_rad'] * 1e3:>10.2f} "
                     f"{e['energy_in_J'] * 1e3:>7.3f} {e['energy_out_J'] * 1e3:>7.3f} {e['pc_active_ticks']:>8}  "
                     f"{'' if err is None else format(err, '.3f')}")
    if offline is not None:
        s = offline["setup"]
        lines.append(f"offline {offline['estimator']}, believing R {s['resistance_ohm']:.4g} ohm, "
                     f"L {s['inductance_H'] * 1e3:.4g} mH, K {s['torque_constant_NmA'] * 1e3:.4g} mN m/A, "
                     f"J {s['inertia_kgm2'] * 1e7:.4g} g cm^2: rms error per event (rad/s), encoder difference "
                     "beside it")
        for row in offline["events"]:
            lines.append(f"{row['index']:>5} {row['rms_error_rad_s']:>10.3f} {row['encoder_rms_error_rad_s']:>10.3f}")
        if "max_abs_difference_from_live_rad_s" in offline:
            lines.append(f"largest difference from the live estimate: "
                         f"{offline['max_abs_difference_from_live_rad_s']:.3g} rad/s")
    return "\n".join(lines)
