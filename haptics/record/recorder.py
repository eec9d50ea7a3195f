"""Recording a run to Rerun: signals on the tick and time timelines, raw samples, scene geometry
with the device's pose, contact and fault events, the configuration as recording properties.

The loop fills its preallocated columns; the recorder sends them to Rerun in blocks with
``send_columns``, never one ``log`` call per tick per signal. A block is due every
``flush_interval_s`` of ticks; it is sent one entity per tick over the following ticks (one
``send_columns`` call fits in the idle time of a real-time tick, several do not), then its
integrity check (``integrity/blocks``, below), and the block ends with a flush of the file and
the note of the file's size in its sidecar (:func:`sidecar_path`). So a process killed outright
(SIGKILL) leaves a file that reads back up to its last completed block; a normal end, an
exception, SIGINT and SIGTERM (through :meth:`HapticLoop.request_stop`) send everything and close
the file with its footer.

Rerun's file format carries no checksum of its data, so each block carries its own: one row of
``integrity/blocks`` at the block's first tick, ``first_tick``, ``end_tick`` (one past its last),
and per entity whose values replay and export read (the per-tick scalar ones, a planar run's
2-D points, the contact and fault events the block sent) its name in ``entities``, its rows in
``rows`` and its CRC-32 in ``crc32`` (:func:`block_crc`, :func:`rows_crc`);
:mod:`haptics.record.replay` recomputes them. The ``integrity`` property says that a file has
them, and holds the check of the ``config``, ``estimator_setup`` and ``run`` properties.

While a recording is written, its file is locked (``flock``, exclusive): a second recorder to
the same path is refused before it touches the file.

Entities (all on the ``tick`` sequence timeline and the ``time`` duration timeline):

* ``signals/position``: handle angle from the encoder, and the true one (rad);
* ``signals/speed``: the true handle speed and every estimator's (rad/s, at the handle);
* ``signals/torque``: the scene's torque and the torque written (N m); ``signals/torque/contacts``:
  a marker at each contact's onset;
* ``signals/energy``: observed, true, and dissipated by the controller (J);
* ``signals/state``: the controller's alpha (N m s/rad), the scene's contact depth (rad), the
  fault code (0 for none, see :class:`haptics.loop.safety.Fault`) and the driver command written (A
  in current mode, V in voltage mode);
* ``samples``: the raw sample per tick, ``t_s``, ``counts``, ``current_A``, ``voltage_V``,
  ``edge_t_s`` (for offline re-estimation; counts are exact in float64 up to 2^53);
* ``device/handle``: the handle's rotation (a transform every ``pose_every`` ticks), under it the
  handle's geometry; ``scene``: the scene's static geometry;
* ``events/contacts``: one row per contact at its onset tick, its statistics as values and a text
  line; ``events/faults``: one row per fault onset;
* ``integrity/blocks``: one row per block, its integrity check (above);
* ``signals/scene/PLOT``: the scene's own per-tick quantities
  (:attr:`scenes.base.Scene.quantities`), one entity per plot, its series the plot's
  quantities in order (the steer-by-wire vehicle's yaw rate, lateral acceleration, slip angles,
  aligning torques);
* over a device link only: ``link``, per tick the link event code (0 for a fresh frame, see
  :class:`haptics.link.stats.LinkEvent`), the command-to-feedback latency (us, NaN on ticks that
  acknowledged no new command) and the frames waiting; ``events/link``: one row per link event
  onset.

Properties: ``integrity`` (the checks' algorithm and entity), ``config`` (every device
parameter, ``section.key``, every estimator's and the believed model, ``estimators.NAME.KEY``),
``estimator_setup`` (what the estimators believed: tick, counts per rev, motor constants,
inertia), ``run`` (scene, velocity source, estimators, passivity, seed), ``scene`` (for each
``signals/scene/PLOT`` entity its columns, comma-separated); at the end ``scene_report``, the
scene's summary of the run (:meth:`scenes.base.Scene.summarize`, nested keys joined by dots);
over a link, ``link`` at the end: the link's counters (frames, CRC errors, gaps, frames lost,
timeouts, disconnects, ...) and latency.

The machinery is :class:`BlockRecorder`'s: the file's lock, the stream and its properties, the
blocks and their parts, their integrity checks, the flush and the sidecar, the events; a
recorder adds its entities (:class:`Recorder`, the rotary device's above;
:class:`haptics.planar.recording.PlanarRecorder`, the pantograph's in 2-D). Its
:class:`~haptics.record.layouts.Layout` says which per-tick entities it writes, for
:mod:`haptics.record.replay`.
"""

from __future__ import annotations

import dataclasses
import fcntl
import io
import json
import math
import os
import stat
import tempfile
import warnings
import zlib
from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import mujoco
import numpy as np
import rerun as rr
from numpy.typing import NDArray

from estimation import checks
from estimation.errors import ConfigError
from haptics.device.config import DeviceConfig, flat_config
from haptics.link.stats import LINK_COLUMNS, LinkStats
from haptics.loop.contacts import ContactEvent, ContactTracker
from haptics.loop.rotary import scene_arrays
from haptics.loop.safety import Fault
from haptics.record.layouts import ROTARY, SIGNALS, Layout, blueprint, scene_plots
from scenes import Scene

__all__ = ["APPLICATION_ID", "CHECKED_PROPERTIES", "INTEGRITY", "BlockRecorder", "Recorder", "RecordingParams",
           "block_crc", "flat_values", "read_sidecar", "rows_crc", "sidecar_path"]

APPLICATION_ID = "haptics"
#: The entity of the blocks' integrity checks, one row per block.
INTEGRITY = "integrity/blocks"
#: The properties whose check the ``integrity`` property holds (what a replay reads), in order.
CHECKED_PROPERTIES = ("config", "estimator_setup", "run")
#: The longest sidecar read: two integers and a space.
_SIDECAR_MAX_BYTES = 64


@dataclass(frozen=True, kw_only=True)
class RecordingParams:
    """Where and how to record.

    Attributes
    ----------
    path : Path
        The ``.rrd`` file to write.
    flush_interval_s : float
        Ticks per block, in seconds of run time (> 0): what a SIGKILL can lose. Each block costs
        one ``send_columns`` call per entity and one ``log`` call for its integrity check,
        whatever its length, so the cost per tick falls as the interval grows.
    pose_every : int
        Ticks between two device poses (integer >= 1).
    spawn : bool
        Also stream to a viewer (where a display exists).
    """

    path: Path
    flush_interval_s: float = 1.0
    pose_every: int = 10
    spawn: bool = False

    def __post_init__(self) -> None:
        path = Path(self.path)
        object.__setattr__(self, "path", path)
        if not str(self.path) or path.name in ("", ".", ".."):
            raise ConfigError("record", str(self.path), "a file name")
        try:
            exists = path.exists()
            if exists and not path.is_file():
                raise ConfigError("record", str(path), "a regular file (this is a directory, a device or a pipe)")
            if not path.parent.is_dir():
                raise ConfigError("record", str(path), "a file in an existing directory")
            if not os.access(path.parent, os.W_OK) or (exists and not os.access(path, os.W_OK)):
                raise ConfigError("record", str(path), "a file this process may write")
        except OSError as error:  # a name too long for the file system, a loop of links
            raise ConfigError("record", str(path), f"a path the file system takes ({error.strerror})") from None
        checks.positive("flush_interval_s", self.flush_interval_s)
        checks.integer_at_least("pose_every", self.pose_every, 1)


def sidecar_path(path: Path) -> Path:
    """Where the size of a recording's last completed block is kept while it is written."""
    return path.with_name(path.name + ".flushed")


def read_sidecar(path: Path) -> tuple[int, int] | None:
    """The file's size and its ticks at the last completed block of the recording ``path``, as
    its sidecar names them; ``None`` without a sidecar that is a regular file holding two
    integers (a pipe or a device there is never opened for reading)."""
    sidecar = sidecar_path(path)
    try:
        if not stat.S_ISREG(os.stat(sidecar).st_mode):
            return None
        fd = os.open(sidecar, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):  # replaced since it was looked at
            return None
        size, ticks = (int(word) for word in os.read(fd, _SIDECAR_MAX_BYTES).split())
    except (OSError, ValueError):
        return None
    finally:
        os.close(fd)
    return size, ticks


def block_crc(ticks: NDArray[np.int64], values: NDArray[Any]) -> int:
    """The integrity check of one entity's block: the CRC-32 (:func:`zlib.crc32`) of its ticks
    as little-endian int64, continued over its values as stored (float64 scalars, float32 2-D
    positions), little-endian, tick by tick."""
    ticks = np.ascontiguousarray(ticks, dtype="<i8")
    values = np.ascontiguousarray(values, dtype=values.dtype.newbyteorder("<"))
    return zlib.crc32(values, zlib.crc32(ticks))


def rows_crc(rows: Iterable[Mapping[str, Any]]) -> int:
    """The integrity check of rows of named values (events, properties): the CRC-32 of their
    JSON, UTF-8, one line per row, keys sorted, floats as ``repr`` writes them."""
    text = "".join(json.dumps(row, sort_keys=True, separators=(",", ":")) + "\n" for row in rows)
    return zlib.crc32(text.encode())


def _claim(path: Path) -> tuple[io.FileIO, bool]:
    """The recording's file opened without truncation and locked, before Rerun truncates it (Rerun
    writes the same file, not one renamed into place), and whether it was created.

    Raises
    ------
    ConfigError
        (key ``record``) If the path is not a regular file this process may write, or another
        recorder holds its lock.
    """
    flags = os.O_WRONLY | os.O_NONBLOCK | os.O_CLOEXEC  # a pipe opened in its place does not block
    try:
        try:
            fd, created = os.open(path, flags | os.O_CREAT | os.O_EXCL, 0o666), True
        except FileExistsError:
            fd, created = os.open(path, flags), False
    except OSError as error:
        raise ConfigError("record", str(path), f"a regular file this process may write ({error.strerror})") from None
    lock = io.FileIO(fd, "w")  # the descriptor as it is: not opened again, not truncated
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise ConfigError("record", str(path), "a regular file (this is a directory, a device or a pipe)")
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        lock.close()
        raise ConfigError("record", str(path), "a file no other run is writing (another run is recording to "
                                               "it: its file is locked)") from None
    except BaseException:
        lock.close()
        raise
    return lock, created


def _check_sidecar(path: Path) -> None:
    """Remove a sidecar left by an earlier writer of ``path`` (a recording killed there, whose file
    is now replaced); never one that is not a regular file.

    Raises
    ------
    ConfigError
        (key ``record``) If the sidecar is there and not a regular file.
    """
    sidecar = sidecar_path(path)
    try:
        mode = os.lstat(sidecar).st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISREG(mode):
        raise ConfigError("record", str(path), f"a file whose sidecar {sidecar.name} is absent or a regular "
                                               "file (it is a directory, a link, a device or a pipe)")
    sidecar.unlink()


def _stream(params: RecordingParams) -> rr.RecordingStream:
    """The recording's stream, saving to its file (truncated), and to a viewer with ``spawn``.

    Raises
    ------
    ConfigError
        (key ``record``) If Rerun cannot write the file.
    """
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.set_log_time_enabled(False)
    try:
        if params.spawn:
            # a viewer process on the default port, and the file beside it
            rec.spawn(connect=False)
            rec.set_sinks(rr.FileSink(str(params.path)), rr.GrpcSink())
        else:
            rec.save(str(params.path))
    except (RuntimeError, OSError) as error:
        raise ConfigError("record", str(params.path), f"a file that can be written ({error})") from None
    return rec


def _flatten(config: DeviceConfig) -> dict[str, Any]:
    """The ``config`` property: :func:`haptics.device.config.flat_config`, an infinity as its string."""
    return {key: str(value) if isinstance(value, float) and math.isinf(value) else value
            for key, value in flat_config(config).items()}


def flat_values(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A summary's numbers and strings with their nested keys joined by dots, for a property
    (``None`` and lists left out)."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(flat_values(value, f"{prefix}{key}."))
        elif isinstance(value, bool | int | float | str):
            out[f"{prefix}{key}"] = value
    return out


def _quat_xyzw(wxyz: np.ndarray) -> list[float]:
    w, x, y, z = (float(v) for v in wxyz)
    return [x, y, z, w]


class BlockRecorder(ABC):
    """Sends one run's columns to a ``.rrd`` file in blocks (see the module docstring).

    The loop calls :meth:`start` with its columns, :meth:`tick` after every tick and
    :meth:`finish` at the end, whatever the end. A subclass names its :attr:`layout`, sends its
    static content (:meth:`_send_static`) and its own parts of a block (:meth:`_parts`,
    :meth:`_send_entity`), and words its contact events (:meth:`_contact_row`); the scalar
    signals of its layout, the events, a link's columns and the flush are sent here.

    Parameters
    ----------
    params : RecordingParams
        Where and how to record.
    config : DeviceConfig
        The device (each motor's, for several): recorded as the ``config`` property, with what
        its estimators believe (``estimator_setup``).
    run_properties : dict of str to object
        The run's settings (the ``run`` property).
    """

    #: The per-tick entities this recorder writes.
    layout: ClassVar[Layout]
    #: The series that marks each contact's onset (its value: the contact's peak).
    contact_marker: ClassVar[str]

    def __init__(self, params: RecordingParams, config: DeviceConfig, run_properties: dict[str, Any]) -> None:
        self.params = params
        self.dt_s = config.simulation.tick_s
        self._block = max(1, round(params.flush_interval_s / self.dt_s))
        self._ratio = config.mechanism.transmission_ratio
        self._lock, created = _claim(params.path)
        try:
            _check_sidecar(params.path)
            self.rec = rec = _stream(params)
        except BaseException:
            self._lock.close()
            if created:  # nothing left behind
                params.path.unlink(missing_ok=True)
            raise
        checked = dict(zip(CHECKED_PROPERTIES, (_flatten(config), dataclasses.asdict(config.estimator_setup()),
                                                run_properties), strict=True))
        for name, values in checked.items():
            rec.send_property(name, rr.AnyValues(**values))
        rec.send_property("integrity", rr.AnyValues(algorithm="crc32", entity=INTEGRITY,
                                                    properties_crc32=rows_crc(checked.values())))

    # -- what a recorder adds -----------------------------------------------------------------

    @abstractmethod
    def _send_static(self) -> None:
        """The series' names, the geometry and the blueprint, once at the start."""

    @abstractmethod
    def _parts(self) -> list[str]:
        """The per-tick parts of a block, in order: the layout's entities and the recorder's own."""

    @abstractmethod
    def _send_entity(self, part: str, a: int, b: int, ticks: NDArray[np.int64]) -> None:
        """Send ticks ``a`` to ``b`` (``ticks``) of one of the recorder's own parts (not a signal of
        its layout): a scalar entity with :meth:`_send_scalars`, another one whose values replay
        reads with its check noted (:meth:`_note_check`)."""

    @abstractmethod
    def _contact_row(self, event: ContactEvent) -> tuple[dict[str, Any], str, float]:
        """A contact's values, its text line and the value of its onset marker."""

    def _values(self, part: str, a: int, b: int) -> NDArray[np.float64]:
        """Ticks ``a`` to ``b`` of a scalar signal, one row per tick: its layout's columns the
        run has."""
        cols = self._columns
        return np.array([cols[c][a:b] for c in self.layout.signals[part] if c in cols], dtype=np.float64).T

    def _send_scalars(self, part: str, ticks: NDArray[np.int64], values: NDArray[np.float64]) -> None:
        """Send a scalar entity's block, one row of ``values`` per tick of ``ticks``, with its
        check noted."""
        values = np.ascontiguousarray(values, dtype=np.float64)  # as Rerun stores it, tick by tick
        self._note_check(part, ticks, values)
        self.rec.send_columns(part, indexes=self._index(ticks), columns=rr.Scalars.columns(scalars=values))

    def _note_check(self, part: str, ticks: NDArray[np.int64], values: NDArray[Any]) -> None:
        """Note the check of ``part``'s block (:func:`block_crc`), for its ``integrity/blocks`` row."""
        self._checks.append((part, len(ticks), block_crc(ticks, values)))

    # -- the run ------------------------------------------------------------------------------

    def start(self, columns: dict[str, list], speeds: dict[str, Any], contacts: ContactTracker,
              faults: list[tuple[int, Fault]], has_truth: bool, link: LinkStats | None = None,
              ready: list[int] | None = None) -> None:
        """Take the loop's preallocated columns (lists, filled tick by tick), its estimates (per
        estimator), its contact tracker and fault list, over a link its statistics (whose
        columns are among ``columns``), and the count of rows whose estimates are final
        (``ready[0]``: the shadow estimators run off the tick; ``None``: every row the loop has
        run); no row, and no contact event, past it is sent before :meth:`finish`."""
        self._columns, self._speeds = columns, speeds
        self._ready = ready
        self._contacts, self._faults, self._truth = contacts, faults, has_truth
        self._link = link
        self._link_sent = 0
        self._sent = 0  # ticks sent so far
        self._flushed_size = 0  # the file's size at the last flush
        self._pending: list[tuple[int, int, str]] = []  # (start, end, part) still to send
        self._events_sent = 0
        self._faults_sent = 0
        self._checks: list[tuple[str, int, int]] = []  # (entity, rows, CRC-32) of the block being sent
        self._send_static()

    def tick(self, k: int) -> None:
        """After tick ``k``: start a block when one is due, send one part of a pending block.
        A failure closes the recording (:meth:`_abandon`) and is raised."""
        try:
            done = k + 1 if self._ready is None else min(k + 1, self._ready[0])
            if not self._pending and done - self._sent >= self._block:
                self._queue(self._sent, done)
                self._sent = done
            if self._pending:
                self._send_part(*self._pending.pop(0))
        except Exception:  # a failure, not an interrupt: after one, finish still sends everything
            self._abandon()
            raise

    def finish(self, ticks: int, timing: dict[str, Any] | None = None) -> None:
        """Send everything not yet sent, the run's ``timing`` summary (its histogram of periods as
        the bar chart ``timing/period_histogram``, its figures as the ``timing`` property), close
        the file, remove its sidecar and release its lock. A failure closes the recording
        (:meth:`_abandon`) and is raised."""
        try:
            while self._pending:
                self._send_part(*self._pending.pop(0))
            if ticks > self._sent:
                self._queue(self._sent, ticks)
                self._sent = ticks
                while self._pending:
                    self._send_part(*self._pending.pop(0))
            if timing is not None:
                self._send_timing(timing)
            if self._link is not None:
                summary = self._link.summary(ticks)
                counters = {k: v for k, v in summary.items() if isinstance(v, int | float)}
                counters.update({f"latency_us.{k}": v for k, v in (summary["latency_us"] or {}).items()})
                self.rec.send_property("link", rr.AnyValues(**counters))
            self.rec.flush()
            self.rec.disconnect()
            # while the file is still locked: a run to the same path after this one keeps its own
            sidecar_path(self.params.path).unlink(missing_ok=True)
        except BaseException:
            self._abandon()
            raise
        self._lock.close()

    def _abandon(self) -> None:
        """After a failure: close the stream (what it holds goes to the file, as far as it can) and
        release the file's lock; the sidecar stays, naming the last completed block."""
        try:
            self.rec.disconnect()
        finally:
            self._lock.close()

    def _send_timing(self, timing: dict[str, Any]) -> None:
        histogram = timing.get("period_histogram")
        if histogram is not None:
            counts = np.array(histogram["counts"], dtype=np.float64)
            width = histogram["bin_us"]
            self.rec.log("timing/period_histogram", rr.BarChart(counts, abscissa=np.arange(counts.size) * width,
                                                                 widths=np.full(counts.size, width)), static=True)
        figures = {key: value for key, value in flat_values(timing).items()
                   if isinstance(value, int | float) and not key.startswith("period_histogram")}
        self.rec.send_property("timing", rr.AnyValues(mode=timing["mode"], **figures))

    def _queue(self, a: int, b: int) -> None:
        parts = [*self._parts(), "events", "integrity", "flush"]
        if self._link is not None:
            parts.insert(-2, "link")
        self._pending.extend((a, b, part) for part in parts)

    def _send_part(self, a: int, b: int, part: str) -> None:
        ticks = np.arange(a, b)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if part in self.layout.signals:
                self._send_scalars(part, ticks, self._values(part, a, b))
            elif part == "link":
                cols = self._columns
                self._send_scalars(part, ticks, np.array([cols[c][a:b] for c in LINK_COLUMNS], dtype=np.float64).T)
            elif part == "events":
                self._send_events()
            elif part == "integrity":
                self._send_checks(a, b)
            elif part == "flush":
                self.rec.flush()
                self._mark_flushed(b)
            else:
                self._send_entity(part, a, b, ticks)

    def _send_checks(self, a: int, b: int) -> None:
        """The block's ``integrity/blocks`` row, before its flush: a torn tail salvaged up to the
        sidecar's size still has it."""
        entities, rows, crcs = zip(*self._checks, strict=True)
        self._at(a)
        self.rec.log(INTEGRITY, rr.AnyValues(first_tick=a, end_tick=b, entities=list(entities), rows=list(rows),
                                             crc32=list(crcs)))
        self.rec.reset_time()
        self._checks = []

    def _mark_flushed(self, ticks: int) -> None:
        """Note the size of the file with the block up to ``ticks`` flushed, in the sidecar.

        Raises
        ------
        OSError
            If the file did not grow with the block: the writer failed (a full disk, a file size
            limit), which Rerun only logs; the guarded recorder then stops recording and the run
            reports it.
        """
        path = self.params.path
        size = os.fstat(self._lock.fileno()).st_size  # the file Rerun writes, whatever its path is now
        if size <= self._flushed_size:
            raise OSError(f"the recording stopped growing at {size} bytes at tick {ticks}: writing it failed "
                          "(a full disk, a file size limit?)")
        self._flushed_size = size
        sidecar = sidecar_path(path)
        # a name of its own (O_EXCL), beside the sidecar, renamed over it once written, removed if that
        # fails; readable by whoever may read the recording
        fd, temporary = tempfile.mkstemp(prefix=f"{sidecar.name}.", suffix=".tmp", dir=path.parent)
        try:
            os.fchmod(fd, stat.S_IMODE(os.fstat(self._lock.fileno()).st_mode))
            with os.fdopen(fd, "w") as out:
                out.write(f"{size} {ticks}\n")
            os.replace(temporary, sidecar)
        except BaseException:
            Path(temporary).unlink(missing_ok=True)
            raise

    def _index(self, ticks: np.ndarray) -> list[rr.TimeColumn]:
        """The two timelines of a block of rows: the tick, and the time ``tick * dt``."""
        return [rr.TimeColumn("tick", sequence=ticks), rr.TimeColumn("time", duration=ticks * self.dt_s)]

    def _at(self, tick: int) -> None:
        """Put the next ``log`` calls at ``tick`` on both timelines."""
        self.rec.set_time("tick", sequence=tick)
        self.rec.set_time("time", duration=tick * self.dt_s)

    def _send_events(self) -> None:
        rec = self.rec
        events = self._contacts.events
        link_events = self._link.events if self._link is not None else []
        if len(events) == self._events_sent and len(self._faults) == self._faults_sent and len(
                link_events) == self._link_sent:
            return
        ready = math.inf if self._ready is None else self._ready[0]
        contacts, faults = [], []  # the rows sent, for the block's check
        for event in events[self._events_sent:]:
            if (event.release_tick or event.onset_tick) > ready:
                break  # its estimates are not all final yet: sent with a later block
            values, text, marker = self._contact_row(event)
            self._at(event.onset_tick)
            rec.log("events/contacts", rr.AnyValues(**values), rr.TextLog(text, level="INFO"))
            rec.log(self.contact_marker, rr.Scalars(marker))
            contacts.append(values)
            self._events_sent += 1
        for tick, fault in self._faults[self._faults_sent:]:
            self._at(tick)
            rec.log("events/faults", rr.AnyValues(kind=fault.label, code=int(fault)),
                    rr.TextLog(f"fault: {fault.label} at tick {tick}", level="WARN"))
            faults.append({"tick": tick, "kind": fault.label, "code": int(fault)})
        self._faults_sent = len(self._faults)
        for entity, rows in (("events/contacts", contacts), ("events/faults", faults)):
            if rows:
                self._checks.append((entity, len(rows), rows_crc(rows)))
        for tick, event in link_events[self._link_sent:]:
            self._at(tick)
            rec.log("events/link", rr.AnyValues(kind=event.label, code=int(event)),
                    rr.TextLog(f"link: {event.label} at tick {tick}", level="WARN"))
        self._link_sent = len(link_events)
        rec.reset_time()


class Recorder(BlockRecorder):
    """Records a run of the rotary loop (:class:`haptics.loop.rotary.HapticLoop`; module docstring).

    Parameters
    ----------
    params : RecordingParams
        As :class:`BlockRecorder`'s.
    config : DeviceConfig
        As :class:`BlockRecorder`'s.
    run_properties : dict of str to object
        As :class:`BlockRecorder`'s.
    model : MjModel
        The device's MuJoCo model with the scene's geometry, drawn in the 3D view.
    """

    layout = ROTARY
    contact_marker = "signals/torque/contacts"

    def __init__(self, params: RecordingParams, config: DeviceConfig, run_properties: dict[str, Any],
                 model: mujoco.MjModel) -> None:
        super().__init__(params, config, run_properties)
        self._model = model

    def start(self, columns: dict[str, list], speeds: dict[str, Any], contacts: ContactTracker,
              faults: list[tuple[int, Fault]], has_truth: bool, link: LinkStats | None = None, *,
              ready: list[int] | None = None, scene: Scene | None = None) -> None:
        """As :meth:`BlockRecorder.start`, with the ``scene`` that runs: its quantities' columns
        are among ``columns`` (``signals/scene/PLOT``), its summary is the ``scene_report``
        property at the end."""
        self._scene = scene
        self._scene_plots = {entity: (name, [q.column for q in qs])
                             for entity, (name, qs) in scene_plots(scene.quantities if scene else ()).items()}
        if self._scene_plots:
            self.rec.send_property("scene", rr.AnyValues(**{e: ",".join(c) for e, (_, c) in self._scene_plots.items()}))
        super().start(columns, speeds, contacts, faults, has_truth, link, ready)

    def finish(self, ticks: int, timing: dict[str, Any] | None = None) -> None:
        """The scene's summary of the run as the ``scene_report`` property, then as
        :meth:`BlockRecorder.finish`."""
        if self._scene is not None:
            cols = {name: np.array(values[:ticks], dtype=np.float64) for name, values in self._columns.items()}
            speed = np.array(next(iter(self._speeds.values()))[:ticks]) / self._ratio
            report = self._scene.summarize(scene_arrays(cols, speed), self.dt_s)
            self.rec.send_property("scene_report", rr.AnyValues(scene=self._scene.name, **flat_values(report)))
        super().finish(ticks, timing)

    # -- static content -----------------------------------------------------------------------

    def _send_static(self) -> None:
        rec = self.rec
        names = {"signals/position": ["angle (encoder)", "angle (true)"],
                 "signals/torque": ["scene", "written"],
                 "signals/energy": ["observed", "true", "dissipated by controller"],
                 "signals/state": ["passivity alpha", "contact depth", "fault code", "command (A or V)"]}
        for entity, series in names.items():
            rec.log(entity, rr.SeriesLines(names=series), static=True)
        for entity, (_, columns) in self._scene_plots.items():
            labels = {q.column: q.label for q in self._scene.quantities}
            rec.log(entity, rr.SeriesLines(names=[labels[c] for c in columns]), static=True)
        rec.log("signals/speed", rr.SeriesLines(names=["true", *self._speeds]), static=True)
        rec.log(self.contact_marker, rr.SeriesPoints(markers=["diamond"], marker_sizes=[6.0]), static=True)
        if self._link is not None:
            rec.log("link", rr.SeriesLines(names=["link event code", "latency (us)", "frames waiting"]), static=True)
        self._send_geometry()
        rec.send_blueprint(blueprint(scene=[(entity, name) for entity, (name, _) in self._scene_plots.items()]))

    def _send_geometry(self) -> None:
        """Boxes and cylinders of the model: the handle's under ``device/handle``, the rest static."""
        m = self._model
        handle = m.body("handle0").id
        for g in range(m.ngeom):
            geom = m.geom(g)
            body = int(m.geom_bodyid[g])
            on_handle = body == handle
            entity = f"device/handle/{geom.name or g}" if on_handle else f"scene/{geom.name or g}"
            pos = m.geom_pos[g].copy()
            quat = m.geom_quat[g].copy()
            if not on_handle:
                # static bodies of the scene: compose the body's pose
                bq = m.body_quat[body]
                res = np.zeros(4)
                mujoco.mju_mulQuat(res, bq, quat)
                quat = res
                rotated = np.zeros(3)
                mujoco.mju_rotVecQuat(rotated, pos, bq)
                pos = m.body_pos[body] + rotated
            rgba = (np.clip(m.geom_rgba[g], 0, 1) * 255).astype(np.uint8)
            size = m.geom_size[g]
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
                shape = rr.Boxes3D(half_sizes=[size.tolist()], centers=[pos.tolist()],
                                   quaternions=[_quat_xyzw(quat)], colors=[rgba], fill_mode="solid")
            elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER:
                shape = rr.Cylinders3D(lengths=[2 * float(size[1])], radii=[float(size[0])], centers=[pos.tolist()],
                                       quaternions=[_quat_xyzw(quat)], colors=[rgba], fill_mode="solid")
            else:
                continue
            self.rec.log(entity, shape, static=True)

    # -- the blocks ---------------------------------------------------------------------------

    def _parts(self) -> list[str]:
        return [*SIGNALS, "signals/speed", *self._scene_plots, "device/handle"]

    def _send_entity(self, part: str, a: int, b: int, ticks: NDArray[np.int64]) -> None:
        rec, cols = self.rec, self._columns
        if part in self._scene_plots:
            self._send_scalars(part, ticks, np.array([cols[c][a:b] for c in self._scene_plots[part][1]],
                                                     dtype=np.float64).T)
        elif part == "signals/speed":
            truth = cols["true_speed_rad_s"][a:b] if self._truth else [math.nan] * (b - a)
            data = np.empty((b - a, 1 + len(self._speeds)))
            data[:, 0] = truth
            for j, v in enumerate(self._speeds.values(), start=1):
                data[:, j] = v[a:b]
            data[:, 1:] /= self._ratio
            self._send_scalars(part, ticks, data)
        else:  # device/handle: drawn only, not checked
            first = -(-a // self.params.pose_every) * self.params.pose_every
            sel = np.arange(first, b, self.params.pose_every)
            if sel.size:
                angle = np.array(cols["angle_rad"][first:b:self.params.pose_every])
                q = np.zeros((sel.size, 4))
                q[:, 2] = np.sin(0.5 * angle)
                q[:, 3] = np.cos(0.5 * angle)
                rec.send_columns(part, indexes=self._index(sel), columns=rr.Transform3D.columns(quaternion=q))

    def _contact_row(self, event: ContactEvent) -> tuple[dict[str, Any], str, float]:
        stats = self._contact_errors(event.onset_tick, event.release_tick or event.onset_tick)
        values = {k: (-1 if v is None else v) for k, v in event.to_json().items()}
        values.update({f"error_rms.{name}": err for name, err in stats.items()})
        text = (f"contact {event.index}: tick {event.onset_tick}, {event.duration_s:.3f} s, "
                f"peak {event.peak_torque_Nm * 1e3:.2f} mN m, depth {event.max_depth_rad * 1e3:.2f} mrad")
        return values, text, event.peak_torque_Nm

    def _contact_errors(self, onset: int, release: int) -> dict[str, float]:
        """rms error of each estimator's handle speed against the truth during the contact."""
        if not self._truth or release <= onset:
            return {}
        truth = np.array(self._columns["true_speed_rad_s"][onset:release])
        return {name: float(np.sqrt(np.mean((np.array(v[onset:release]) / self._ratio - truth) ** 2)))
                for name, v in self._speeds.items()}
