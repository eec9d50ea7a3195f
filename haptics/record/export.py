"""Exporting a recording read back (:class:`haptics.record.replay.Recording`) to other tools'
formats: Parquet, CSV, MATLAB and MCAP.

Every format is written from one :class:`Tables`, built by :func:`tables`: the per-tick columns
in order (``tick``, ``time_s``, every column of the layout's signals with its unit in its name,
the true and each estimator's speed, the raw samples, a planar run's movable objects, a link's
columns), which columns each of the recording's entities carries, the events (contacts, faults,
link events) and the recording's properties. :func:`export` picks the writer by the output's
suffix; docs/export.md describes each format's layout.

pyarrow (Parquet) and mcap (MCAP) are the ``export`` extra; they are imported by the writers
that need them, and their absence raises :class:`ExportError` naming the extra.
"""

from __future__ import annotations

import csv
import importlib
import json
import math
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from estimation.errors import HapticsError
from haptics.link.stats import LINK_COLUMNS, LinkEvent
from haptics.loop.rotary import TRUTH_COLUMNS
from haptics.record.layouts import PLANAR
from haptics.record.replay import Recording

__all__ = ["EVENT_KINDS", "EXTRA", "FORMATS", "MATLAB_NAME_MAX", "ExportError", "Tables", "check_output",
           "events_path", "export", "export_csv", "export_mat", "export_mcap", "export_parquet", "log_times_ns",
           "matlab_names", "properties_path", "tables"]

#: The extra that installs the optional writers' packages.
EXTRA = "pip install 'haptics[export]'"
#: The longest MATLAB identifier (``namelengthmax``).
MATLAB_NAME_MAX = 63
#: The kinds of events, in the order they are listed at a tick.
EVENT_KINDS = ("contacts", "faults", "link")
#: A contact's values listed first (the rest as recorded).
_CONTACT_FIRST = ("index", "onset_tick", "release_tick", "duration_s")
#: The fields every event of a kind has, and their JSON types (a contact's others are as recorded).
_EVENT_FIELDS: dict[str, dict[str, str]] = {
    "contacts": {"tick": "integer", "time_s": "number"},
    "faults": {"tick": "integer", "time_s": "number", "kind": "string", "code": "integer"},
    "link": {"tick": "integer", "time_s": "number", "kind": "string", "code": "integer"},
}
#: The event table's ``event`` word for each kind.
_EVENT_WORDS = {"contacts": "contact", "faults": "fault", "link": "link"}


class ExportError(HapticsError):
    """A recording that cannot be exported where asked; the message says why, in one line."""


@dataclass(frozen=True)
class Tables:
    """A recording as tables, what every format is written from.

    Attributes
    ----------
    columns : dict of str to ndarray
        The per-tick columns in order, one row per tick: ``tick`` (int64), ``time_s`` (the run's
        time, ``tick * dt``, s) and the recorded signals (float64, their units in their names:
        counts, fault and link codes are whole numbers in float64, as recorded).
    groups : dict of str to tuple of str
        Each per-tick entity of the recording and the columns it carries, in order (a name may
        be in two groups: the planar samples of both axes carry the one ``t_s``).
    events : dict of str to list of dict
        ``contacts``, ``faults`` and ``link``: one row per event, ``tick`` (its onset) and
        ``time_s`` first, then its recorded values.
    properties : dict of str to dict
        The recording's properties: ``config``, ``estimator_setup``, ``run``.
    source : dict of str to object
        Where the tables come from: the file, its layout (``rotary`` or ``planar``), its ticks,
        the tick (s), and whether the file was salvaged from a kill.
    """

    columns: dict[str, NDArray[Any]]
    groups: dict[str, tuple[str, ...]]
    events: dict[str, list[dict[str, Any]]]
    properties: dict[str, dict[str, Any]]
    source: dict[str, Any]

    @property
    def ticks(self) -> int:
        """The rows of the per-tick table."""
        return int(self.columns["tick"].shape[0])

    def event_fields(self, kind: str) -> dict[str, str]:
        """The fields of one kind of events, in order, and their JSON types (``integer``,
        ``number``, ``string`` or ``boolean``; ``number`` where the rows mix them)."""
        rows = self.events[kind]
        names = list(_EVENT_FIELDS[kind])
        for row in rows:
            names.extend(k for k in row if k not in names)
        return {name: _json_type([row.get(name) for row in rows], _EVENT_FIELDS[kind].get(name, "number"))
                for name in names}

    def event_rows(self) -> dict[str, list[Any]]:
        """Every event in one table, by tick (at a tick: contacts, faults, link events), as
        columns: ``event`` (``contact``, ``fault`` or ``link``), ``tick``, ``time_s``, ``kind``
        and ``code`` (a fault's or link event's), then the contacts' values; ``None`` where a
        row has no such value."""
        rows = sorted(((row["tick"], order, _EVENT_WORDS[kind], row) for order, kind in enumerate(EVENT_KINDS)
                       for row in self.events[kind]), key=lambda r: (r[0], r[1]))
        names = ["event", "tick", "time_s", "kind", "code"]
        for _, _, _, row in rows:
            names.extend(k for k in row if k not in names)
        table: dict[str, list[Any]] = {name: [] for name in names}
        for _, _, word, row in rows:
            table["event"].append(word)
            for name in names[1:]:
                table[name].append(row.get(name))
        return table


def tables(recording: Recording) -> Tables:
    """The per-tick columns, groups, events and properties of ``recording`` (see :class:`Tables`).

    Speeds are named as the loop names its columns: the true speed ``true_speed_rad_s`` and each
    estimator's ``speed_NAME_rad_s`` (rad/s at the handle) on the rotary device; per joint
    ``true_speed0_rad_s`` and ``speed0_NAME_rad_s`` (and ``1``) on the planar one. A run
    without the simulated truth (a board) has no true angle or true energy column (its true
    speed is NaN, as recorded).

    Raises
    ------
    ExportError
        If an entity carries columns its layout does not name.
    """
    layout = recording.layout
    planar = layout is PLANAR
    ticks = recording.signals[layout.samples[0]][0].astype(np.int64)
    dt = float(recording.config["simulation.tick_s"])
    columns: dict[str, NDArray[Any]] = {"tick": ticks, "time_s": ticks * dt}
    groups: dict[str, tuple[str, ...]] = {}

    def add(entity: str, names: tuple[str, ...], entity_ticks: NDArray[np.int64], values: NDArray[np.float64]) -> None:
        values = _aligned(ticks, entity_ticks, values)
        for j, name in enumerate(names):
            column = np.ascontiguousarray(values[:, j])
            if name not in columns:
                columns[name] = column
            elif not np.array_equal(columns[name].view(np.int64), column.view(np.int64)):
                # one loop column sent with two entities (the planar samples' t_s) is one column
                raise ExportError(f"{entity} carries a {name} unlike the one before it")
        groups[entity] = names

    def signal(entity: str, names: tuple[str, ...]) -> None:
        entity_ticks, values = recording.signals[entity]
        add(entity, _present(entity, names, values.shape[1]), entity_ticks, values)

    for entity, names in layout.signals.items():
        if entity not in layout.samples:
            signal(entity, names)
    for axis, entity in enumerate(layout.speeds):
        a = str(axis) if planar else ""
        signal(entity, (f"true_speed{a}_rad_s", *(f"speed{a}_{name}_rad_s" for name in recording.estimators)))
    for entity in layout.samples:
        signal(entity, layout.signals[entity])
    for entity, (entity_ticks, positions) in sorted(recording.plane.items()):
        found = re.fullmatch(r"plane/world/objects/(\d+)", entity)
        if found and entity_ticks is not None:
            i = found.group(1)
            add(entity, (f"object{i}_x_m", f"object{i}_y_m"), entity_ticks, positions[:, 0, :])
    if "link" in recording.signals:
        signal("link", LINK_COLUMNS)

    events: dict[str, list[dict[str, Any]]] = {
        "contacts": [{"tick": e["onset_tick"], "time_s": e["onset_tick"] * dt,
                      **{k: e[k] for k in _CONTACT_FIRST if k in e}, **e} for e in recording.events],
        "faults": [{"tick": f["tick"], "time_s": f["tick"] * dt, **f} for f in recording.faults],
        "link": _link_events(columns, dt),
    }
    properties = {"config": dict(recording.config), "estimator_setup": dict(recording.setup),
                  "run": dict(recording.run)}
    source = {"file": str(recording.path), "layout": "planar" if planar else "rotary", "ticks": int(ticks.shape[0]),
              "tick_s": dt, "salvaged": recording.salvaged}
    return Tables(columns, groups, events, properties, source)


def _json_type(values: list[Any], default: str) -> str:
    """The JSON Schema type of a field's values (``default`` for no values)."""
    present = [v for v in values if v is not None]
    if not present:
        return default
    if all(isinstance(v, str) for v in present):
        return "string"
    if all(isinstance(v, bool) for v in present):
        return "boolean"
    if all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return "integer"
    return "number"


def _present(entity: str, names: tuple[str, ...], width: int) -> tuple[str, ...]:
    """The columns an entity of ``width`` values carries: all its layout names, or without the
    truth's (the recorder leaves them out of a run on a board)."""
    if width == len(names):
        return names
    measured = tuple(n for n in names if n not in TRUTH_COLUMNS)
    if width == len(measured):
        return measured
    raise ExportError(f"{entity} carries {width} values per tick, its layout names {len(names)}: {', '.join(names)}")


def _aligned(ticks: NDArray[np.int64], entity_ticks: NDArray[np.int64],
             values: NDArray[np.float64]) -> NDArray[np.float64]:
    """An entity's rows at the table's ``ticks`` (NaN at a tick it has no row for)."""
    if entity_ticks.shape == ticks.shape and np.array_equal(entity_ticks, ticks):
        return values
    out = np.full((ticks.shape[0], values.shape[1]), np.nan)
    at = np.searchsorted(ticks, entity_ticks)
    inside = at < ticks.shape[0]
    inside[inside] = ticks[at[inside]] == entity_ticks[inside]
    out[at[inside]] = values[inside]
    return out


def _link_events(columns: Mapping[str, NDArray[Any]], dt: float) -> list[dict[str, Any]]:
    """The link events' onsets from the per-tick link event code, as the loop's link statistics
    list them (and the recording's ``events/link``): a tick whose event is not ``none`` and not
    the previous tick's."""
    if "link_event" not in columns:
        return []
    code = columns["link_event"]
    previous = np.concatenate([[0.0], code[:-1]])
    onsets = np.flatnonzero(np.isfinite(code) & (code != 0) & (code != previous))
    ticks = columns["tick"]
    return [{"tick": int(ticks[i]), "time_s": int(ticks[i]) * dt, "kind": LinkEvent(int(code[i])).label,
             "code": int(code[i])} for i in onsets]


# -- the formats ------------------------------------------------------------------------------------


def events_path(path: Path) -> Path:
    """The events' file beside a Parquet or CSV export: ``OUT.parquet`` -> ``OUT.events.parquet``."""
    return path.with_name(f"{path.stem}.events{path.suffix}")


def properties_path(path: Path) -> Path:
    """The properties' file beside a CSV export: ``OUT.csv`` -> ``OUT.properties.json``."""
    return path.with_name(f"{path.stem}.properties.json")


def _import(module: str, suffix: str) -> ModuleType:
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ExportError(f"writing {suffix} needs {module.split('.')[0]}: {EXTRA}") from None


def _json_value(value: Any) -> Any:
    """``value`` for JSON: a non-finite float (NaN is not JSON) is ``None`` (null)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Mapping):
        return {k: _json_value(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_value(v) for v in value]
    return value


#: A message's JSON (its non-finite values already ``None``).
_compact = json.JSONEncoder(allow_nan=False, separators=(",", ":")).encode


def _json(value: Any) -> str:
    return json.dumps(_json_value(value), allow_nan=False)


def _metadata(t: Tables) -> dict[str, str]:
    """The properties and the source, each as a JSON object."""
    return {**{name: _json(values) for name, values in t.properties.items()}, "export": _json(t.source)}


def _unwritable(path: Path, error: OSError) -> ExportError:
    return ExportError(f"{path}: cannot write it ({error.strerror or error})")


def export_parquet(t: Tables, path: Path) -> list[Path]:
    """Write the per-tick table to ``path`` and the events to :func:`events_path` with pyarrow.

    Each file's key-value metadata holds the properties (``config``, ``estimator_setup``,
    ``run``) and ``export`` (the source file, layout, ticks, tick in s, salvaged), each a JSON
    object.

    Returns
    -------
    list of Path
        The files written.
    """
    pa = _import("pyarrow", ".parquet")
    pq = _import("pyarrow.parquet", ".parquet")
    metadata = _metadata(t)
    table = pa.table({name: pa.array(values) for name, values in t.columns.items()}).replace_schema_metadata(metadata)
    rows = t.event_rows()
    types = {"event": pa.string(), "tick": pa.int64(), "time_s": pa.float64(), "kind": pa.string(), "code": pa.int64()}
    events = pa.table({name: pa.array(values, type=types.get(name)) for name, values in rows.items()}
                      ).replace_schema_metadata(metadata)
    out = events_path(path)
    try:
        pq.write_table(table, path)
        pq.write_table(events, out)
    except OSError as e:
        raise _unwritable(path, e) from None
    return [path, out]


def _cell(value: Any) -> str:
    """A CSV cell: a float by ``repr`` (round-trip exact), an empty cell for ``None``."""
    if value is None:
        return ""
    if isinstance(value, float):
        return float.__repr__(value)
    return str(value)


def export_csv(t: Tables, path: Path) -> list[Path]:
    """Write the per-tick table to ``path``, the events to :func:`events_path` and the
    properties to :func:`properties_path`.

    A header line names the columns; each float is printed by ``float.__repr__``, the shortest
    text that reads back to the same float64 (``nan``, ``inf`` and ``-inf`` for the
    non-finite); an empty cell in the events is a value that row does not have.

    Returns
    -------
    list of Path
        The files written.
    """
    rows = t.event_rows()
    out, props = events_path(path), properties_path(path)
    try:
        with path.open("w", newline="") as f:
            writer = csv.writer(f, lineterminator="\n")
            writer.writerow(t.columns)
            cells = [[_cell(v) for v in values.tolist()] for values in t.columns.values()]
            writer.writerows(zip(*cells, strict=True))
        with out.open("w", newline="") as f:
            writer = csv.writer(f, lineterminator="\n")
            writer.writerow(rows)
            writer.writerows(zip(*([_cell(v) for v in values] for values in rows.values()), strict=True))
        props.write_text(json.dumps({k: json.loads(v) for k, v in _metadata(t).items()}, indent=2) + "\n")
    except OSError as e:
        raise _unwritable(path, e) from None
    return [path, out, props]


def matlab_names(names: Iterable[str]) -> dict[str, str]:
    """MATLAB field names for ``names``: every character that is not a letter, digit or
    underscore becomes ``_`` (``current-integral`` -> ``current_integral``,
    ``motor.resistance_ohm`` -> ``motor_resistance_ohm``), a name that does not start with a
    letter gets an ``x`` before it, a name is cut to :data:`MATLAB_NAME_MAX` characters, and a
    name already taken gets ``_2``, ``_3``, ... after it."""
    out: dict[str, str] = {}
    taken: set[str] = set()
    for name in names:
        base = re.sub(r"\W", "_", name, flags=re.ASCII)
        base = (base if base[:1].isalpha() else f"x{base}")[:MATLAB_NAME_MAX]
        field, n = base, 1
        while field in taken:
            n += 1
            field = f"{base[:MATLAB_NAME_MAX - len(str(n)) - 1]}_{n}"
        taken.add(field)
        out[name] = field
    return out


def _mat_struct(values: Mapping[str, Any]) -> dict[str, Any]:
    return {matlab_names(values)[k]: v for k, v in values.items()}


def _mat_value(value: Any) -> Any:
    """A property for MATLAB: a number as a double, a string or a logical as it is."""
    if isinstance(value, bool | str):
        return value
    if isinstance(value, int | float):
        return float(value)
    return str(value)


def _mat_events(t: Tables, kind: str) -> dict[str, Any]:
    """One kind of events as a struct of columns: numbers as doubles (NaN where a row has none),
    strings as a cell array of char."""
    rows = t.events[kind]
    columns: dict[str, Any] = {}
    for name, json_type in t.event_fields(kind).items():
        cells = [row.get(name) for row in rows]
        if json_type == "string":
            columns[name] = np.array(["" if v is None else str(v) for v in cells], dtype=object)
        else:
            columns[name] = np.array([math.nan if v is None else float(v) for v in cells], dtype=np.float64)
    return _mat_struct(columns)


def export_mat(t: Tables, path: Path) -> list[Path]:
    """Write the recording to a MATLAB file with ``scipy.io.savemat`` (compressed): one struct,
    ``recording``.

    Its fields: every per-tick column (a double column vector, ``tick`` too), named by
    :func:`matlab_names` (``speed_current-integral_rad_s`` -> ``speed_current_integral_rad_s``);
    ``events``, a struct of ``contacts``, ``faults`` and ``link``, each a struct of columns (one
    row per event: numbers as doubles, the kinds a cell array of char); ``properties``, a
    struct of ``config``, ``estimator_setup`` and ``run`` (keys by :func:`matlab_names`); and
    ``export``, the source file, layout, ticks, tick (s) and whether the file was salvaged.

    Returns
    -------
    list of Path
        The file written.
    """
    from scipy.io import savemat

    struct: dict[str, Any] = _mat_struct({name: values.astype(np.float64) for name, values in t.columns.items()})
    struct["events"] = {kind: _mat_events(t, kind) for kind in t.events}
    struct["properties"] = {name: _mat_struct({k: _mat_value(v) for k, v in values.items()})
                            for name, values in t.properties.items()}
    struct["export"] = _mat_struct({k: _mat_value(v) for k, v in t.source.items()})
    try:
        savemat(path, {"recording": struct}, do_compression=True, long_field_names=True, oned_as="column")
    except OSError as e:
        raise _unwritable(path, e) from None
    return [path]


def _schema(name: str, fields: Mapping[str, str]) -> bytes:
    """A channel's JSON Schema: an object of ``fields`` (name: type). A number is declared
    ``number`` alone, although a non-finite one is written null: Foxglove's JSON Schema reader
    takes one type per field, not ``["number", "null"]``."""
    properties = {field: ({"type": kind, "description": "null where not finite"} if kind == "number" else
                          {"type": kind}) for field, kind in fields.items()}
    return json.dumps({"title": name, "type": "object", "properties": properties}).encode()


def _nullable(values: NDArray[Any]) -> list[Any]:
    """A column as Python values, ``None`` for a non-finite float."""
    if values.dtype.kind != "f":
        return values.tolist()
    out = values.astype(object)
    out[~np.isfinite(values)] = None
    return out.tolist()


def _schema_name(topic: str) -> str:
    return "haptics." + topic.strip("/").replace("/", ".")


def log_times_ns(t: Tables) -> NDArray[np.int64]:
    """Each tick's time in ns, as Rerun keeps the recording's ``time`` timeline: ``tick * dt``
    in s, times 1e9, cut to whole ns."""
    return (t.columns["time_s"] * 1e9).astype("timedelta64[ns]").astype(np.int64)


def export_mcap(t: Tables, path: Path) -> list[Path]:
    """Write the recording to an MCAP file with the ``mcap`` package: JSON messages
    (``json``) on channels with JSON Schemas (``jsonschema``).

    One channel per per-tick entity, its topic the entity's path (``/signals/position``,
    ``/signals/speed``, ``/samples``, ...; schema ``haptics.signals.position``, ...), one
    message per tick: ``tick`` and the entity's columns. One channel per kind of event,
    ``/events/contacts``, ``/events/faults`` (and ``/events/link`` for a run over a link), one
    message per event at its tick. A message's log and publish time is its tick's time in ns as
    the recording's ``time`` timeline has it (:func:`log_times_ns`); NaN and infinities, not
    JSON, are written null. The properties and the source are metadata records (``config``,
    ``estimator_setup``, ``run``, ``export``), each value a string (a non-string as JSON).

    Returns
    -------
    list of Path
        The file written.
    """
    writer_module = _import("mcap.writer", ".mcap")
    try:
        with path.open("wb") as f:
            writer = writer_module.Writer(f)
            writer.start(profile="", library="haptics export")
            for name, values in t.properties.items():
                writer.add_metadata(name, {k: v if isinstance(v, str) else _json(v) for k, v in values.items()})
            writer.add_metadata("export", {k: v if isinstance(v, str) else _json(v) for k, v in t.source.items()})
            per_tick = []
            for entity, names in t.groups.items():
                topic = f"/{entity}"
                schema = writer.register_schema(name=_schema_name(topic), encoding="jsonschema",
                                                data=_schema(_schema_name(topic),
                                                             {"tick": "integer", **dict.fromkeys(names, "number")}))
                channel = writer.register_channel(topic=topic, message_encoding="json", schema_id=schema)
                per_tick.append((channel, ("tick", *names), list(zip(*(_nullable(t.columns[n]) for n in names),
                                                                         strict=True))))
            kinds = ("contacts", "faults", "link") if "link_event" in t.columns else ("contacts", "faults")
            at_tick: dict[int, list[tuple[int, bytes]]] = {}
            for kind in kinds:
                topic = f"/events/{kind}"
                schema = writer.register_schema(name=_schema_name(topic), encoding="jsonschema",
                                                data=_schema(_schema_name(topic), t.event_fields(kind)))
                channel = writer.register_channel(topic=topic, message_encoding="json", schema_id=schema)
                for row in t.events[kind]:
                    at_tick.setdefault(row["tick"], []).append((channel, _compact(_json_value(row)).encode()))
            times = log_times_ns(t).tolist()
            for k, (tick, time) in enumerate(zip(t.columns["tick"].tolist(), times, strict=True)):
                for channel, names, rows in per_tick:
                    data = _compact(dict(zip(names, (tick, *rows[k]), strict=True))).encode()
                    writer.add_message(channel_id=channel, log_time=time, data=data, publish_time=time)
                for channel, data in at_tick.get(tick, ()):
                    writer.add_message(channel_id=channel, log_time=time, data=data, publish_time=time)
            writer.finish()
    except OSError as e:
        raise _unwritable(path, e) from None
    return [path]


#: The formats by suffix: the writer, and the module it needs beyond the core dependencies.
FORMATS: dict[str, tuple[Callable[[Tables, Path], list[Path]], str | None]] = {
    ".parquet": (export_parquet, "pyarrow.parquet"),
    ".csv": (export_csv, None),
    ".mat": (export_mat, None),
    ".mcap": (export_mcap, "mcap.writer"),
}


def check_output(path: str | Path) -> str:
    """The format of ``path`` (its suffix, lower case), checked before anything is read.

    Raises
    ------
    ExportError
        If the suffix is not one of :data:`FORMATS`, the format's package is missing (the
        message names the ``export`` extra), or a file it would write is there and not a regular
        file (a pipe would block the writer, a device take what it writes).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        shown = f"suffix {path.suffix!r}" if path.suffix else "no suffix"
        raise ExportError(f"{path}: {shown} is no export format; the suffix picks it: "
                          f"{', '.join(FORMATS)}")
    beside = {".parquet": [events_path(path)], ".csv": [events_path(path), properties_path(path)]}
    for out in (path, *beside.get(suffix, [])):
        try:
            if out.exists() and not out.is_file():
                raise ExportError(f"{out}: cannot write it (not a regular file: a directory, a device or a pipe)")
        except OSError as error:  # a name too long for the file system, a loop of links
            raise ExportError(f"{out}: cannot write it ({error.strerror})") from None
    module = FORMATS[suffix][1]
    if module is not None:
        _import(module, suffix)
    return suffix


def export(recording: Recording | Tables, path: str | Path) -> list[Path]:
    """Write ``recording`` to ``path`` in the format its suffix picks (:data:`FORMATS`:
    ``.parquet``, ``.csv``, ``.mat``, ``.mcap``).

    Returns
    -------
    list of Path
        The files written: Parquet and CSV add the events beside the table
        (:func:`events_path`), CSV the properties too (:func:`properties_path`).

    Raises
    ------
    ExportError
        For an unknown suffix, a missing package (see :func:`check_output`), or a file that
        cannot be written.
    """
    path = Path(path)
    writer = FORMATS[check_output(path)][0]
    return writer(recording if isinstance(recording, Tables) else tables(recording), path)
