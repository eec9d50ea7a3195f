"""Each block of a recording carries its integrity check: a bit flipped in a block's values is one
error naming the file, the block and the entity; a torn tail is salvaged with its checks; a file
without checks is read unverified, and said to be; what a replay reads is checked before it is
read. Real recordings, read back from their bytes; the corruptions are written into copies."""

from __future__ import annotations

import re
import struct
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from haptics.cli.main import main
from haptics.loop.rotary import RunResult
from haptics.planar.scenario import planar_scenario
from haptics.record.recorder import INTEGRITY, BlockRecorder, RecordingParams, read_sidecar, sidecar_path
from haptics.record.replay import ReplayError, read_recording
from haptics.scenarios.catalog import scenario

#: The wall in six blocks of 250 ticks: its first contact (ticks 611 to 1392) is in it.
DURATION_S, BLOCK_S, BLOCK = 1.5, 0.25, 250


@dataclass(frozen=True)
class Recorded:
    path: Path
    result: RunResult
    #: What the sidecar named at each block's flush: the file's size and its ticks.
    flushes: list[tuple[int, int]]


@pytest.fixture(scope="module")
def wall(tmp_path_factory) -> Recorded:
    path = tmp_path_factory.mktemp("integrity") / "wall.rrd"
    flushes: list[tuple[int, int]] = []
    original = BlockRecorder._mark_flushed

    def mark_flushed(self: BlockRecorder, ticks: int) -> None:
        original(self, ticks)
        flushes.append(read_sidecar(self.params.path))

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(BlockRecorder, "_mark_flushed", mark_flushed)
        result = scenario("wall").loop(recording=RecordingParams(path=path, flush_interval_s=BLOCK_S)).run(DURATION_S)
    assert len(result.contacts.events) == 1
    return Recorded(path, result, flushes)


def chunks(path: Path) -> list[Any]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = RrdReader(path)
        store = next(s for s in reader.recordings() if s.application_id == "haptics")
        return list(reader.stream(store=store))


def check_rows(path: Path) -> list[dict[str, Any]]:
    return [row for chunk in chunks(path) if chunk.entity_path == f"/{INTEGRITY}"
            for row in chunk.to_record_batch().to_pylist()]


def rewrite(src: Path, out: Path, keep: Callable[[Any], bool],
            add: Callable[[rr.RecordingStream], None] | None = None) -> Path:
    """A copy of the recording ``src`` with its chunks that ``keep`` refuses left out, and what
    ``add`` sends."""
    stream = rr.RecordingStream("haptics", send_properties=False)
    stream.save(str(out))
    rr.send_chunks([c for c in chunks(src) if keep(c)], recording=stream)
    if add is not None:
        add(stream)
    stream.disconnect()
    return out


def flipped(data: bytes, value: float, fmt: str = "<d") -> bytes:
    """``data`` with the lowest exponent bit of ``value`` (stored once in it, as ``fmt``)
    flipped: the value halved or doubled, as a bit flip on a disk or a link does."""
    needle = struct.pack(fmt, value)
    assert data.count(needle) == 1
    at = data.find(needle)
    byte, bit = (6, 0x10) if fmt == "<d" else (2, 0x80)  # bit 52 of a float64, 23 of a float32
    corrupt = bytearray(data)
    corrupt[at + byte] ^= bit
    return bytes(corrupt)


def stored_once(data: bytes, rec, values: np.ndarray, fmt: str = "<d") -> float:
    """A value among ``values`` that nothing else in the recording (another row, a property)
    holds and whose bytes are found once in ``data`` (Rerun compresses some chunks: a value
    repeated is stored once, some not at all as such), so that the bytes found are its block's."""
    properties = [v for table in (rec.config, rec.setup, rec.run) for v in table.values() if isinstance(v, float)]
    everything = np.concatenate([v.ravel() for _, v in rec.signals.values()]
                                + [v.ravel() for ticks, v in rec.plane.values() if ticks is not None] + [properties])
    for value in values:
        if np.count_nonzero(everything == value) == np.count_nonzero(values == value) and data.count(
                struct.pack(fmt, value)) == 1:
            return float(value)
    raise AssertionError("no value stored once, uncompressed")


def replay_line(capsys, *argv: str) -> str:
    """``haptics ARGV`` in this process: its exit status must be 2, its stderr one line."""
    assert main(list(argv)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_each_block_carries_its_check_and_replays_verified(wall):
    rows = check_rows(wall.path)
    assert [(row["first_tick"], row["end_tick"]) for row in rows] == [
        ([a], [a + BLOCK]) for a in range(0, 1500, BLOCK)]
    scalars = dict.fromkeys(("signals/position", "signals/torque", "signals/energy", "signals/state", "samples",
                             "signals/speed"), BLOCK)
    # the contact (ticks 611 to 1392) is sent with the block after its release
    assert [dict(zip(row["entities"], row["rows"], strict=True)) for row in rows] == [scalars] * 5 + [
        {**scalars, "events/contacts": 1}]
    rec = read_recording(wall.path)
    assert rec.verified and not rec.salvaged and rec.ticks == 1500 and rec.warnings(wall.path) == []
    np.testing.assert_array_equal(rec.speed("true"), wall.result.columns["true_speed_rad_s"])


@pytest.mark.parametrize(("entity", "column", "block"), [("signals/speed", 1, 3), ("samples", 4, 1),
                                                         ("signals/torque", 1, 5)])
def test_a_flipped_bit_is_one_error_naming_the_file_the_block_and_the_entity(wall, tmp_path, capsys, entity, column,
                                                                             block):
    """The velocity source's speed, an encoder edge's time, the torque written: each in a block
    of its own; replay and export refuse the file with the same line."""
    data = wall.path.read_bytes()
    rec = read_recording(wall.path)
    ticks = slice(block * BLOCK, (block + 1) * BLOCK)
    value = stored_once(data, rec, rec.signals[entity][1][ticks, column])
    path = tmp_path / "flipped.rrd"
    path.write_bytes(flipped(data, value))
    first, last = block * BLOCK, (block + 1) * BLOCK - 1
    with pytest.raises(ReplayError, match=re.escape(f"{path}: the block of ticks {first} to {last} fails its integrity "
                                                    f"check in {entity}: the file is corrupt (CRC-32 ")) as caught:
        read_recording(path)
    line = f"haptics: error: {caught.value}\n"
    assert replay_line(capsys, "replay", str(path)) == line
    assert replay_line(capsys, "export", str(path), "--to", str(tmp_path / "out.csv")) == line
    assert not (tmp_path / "out.csv").exists()
    assert main(["replay", str(wall.path)]) == 0  # the file it was copied from replays


def test_a_flipped_bit_in_the_properties_replay_reads_is_one_error(wall, tmp_path):
    """The configuration the offline estimators are built from is checked as well."""
    data = wall.path.read_bytes()
    rec = read_recording(wall.path)
    value = stored_once(data, rec, np.array([v for v in rec.config.values() if isinstance(v, float)]))
    path = tmp_path / "flipped.rrd"
    path.write_bytes(flipped(data, value))
    with pytest.raises(ReplayError, match=re.escape(f"{path}: its properties config, estimator_setup, run fail their "
                                                    "integrity check (CRC-32 ")):
        read_recording(path)


def test_a_torn_tail_is_salvaged_with_its_checks(wall, tmp_path):
    """Cut in the block after the third flush, the sidecar beside it: the three blocks read back,
    checked; a bit flipped in the second of them is found."""
    size, ticks = wall.flushes[2]
    data = wall.path.read_bytes()
    torn = tmp_path / "torn.rrd"
    torn.write_bytes(data[:size + 5000])
    sidecar_path(torn).write_text(f"{size} {ticks}\n")
    rec = read_recording(torn)
    assert rec.salvaged and rec.verified and rec.ticks == ticks == 3 * BLOCK
    np.testing.assert_array_equal(rec.signals["samples"][1], read_recording(wall.path).signals["samples"][1][:ticks])
    value = stored_once(data, rec, rec.signals["signals/speed"][1][BLOCK:2 * BLOCK, 1])
    torn.write_bytes(flipped(data[:size + 5000], value))
    with pytest.raises(ReplayError, match="the block of ticks 250 to 499 fails its integrity check in signals/speed"):
        read_recording(torn)


def test_rows_past_the_last_checked_block_are_left_out(wall, tmp_path):
    """A kill between a block's last part and its check: that block is not read."""
    path = rewrite(wall.path, tmp_path / "unchecked.rrd", lambda c: not (
        c.entity_path == f"/{INTEGRITY}" and c.to_record_batch().column("first_tick").to_pylist() == [[1250]]))
    rec = read_recording(path)
    assert rec.verified and rec.ticks == 1250
    for entity in rec.layout.per_tick:
        np.testing.assert_array_equal(rec.signals[entity][0], np.arange(1250))


def test_a_recording_without_checks_is_read_unverified_and_says_so(wall, tmp_path, capsys):
    path = rewrite(wall.path, tmp_path / "earlier.rrd", lambda c: "integrity" not in c.entity_path)
    rec = read_recording(path)
    assert not rec.verified and rec.ticks == 1500
    np.testing.assert_array_equal(rec.signals["samples"][1], read_recording(wall.path).signals["samples"][1])
    assert main(["replay", str(path)]) == 0
    assert capsys.readouterr().err == (f"haptics: warning: {path} has no integrity checks (written by an earlier "
                                       "haptics): read unverified\n")


@pytest.fixture(scope="module")
def planar(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("integrity") / "planar.rrd"
    planar_scenario("planar-wall").loop(recording=RecordingParams(path=path, flush_interval_s=0.1)).run(0.3)
    return path


@pytest.mark.parametrize(("entity", "fmt"), [("samples/axis1", "<d"), ("plane/device/end_effector", "<f")])
def test_the_planar_recorder_checks_its_blocks_and_its_points(planar, tmp_path, entity, fmt):
    """Through the same machinery: the planar scalar entities, and the 2-D points an export reads
    (float32 in the file)."""
    assert {e for row in check_rows(planar) for e in row["entities"]} == {
        "signals/position", "signals/torque", "signals/end_effector", "signals/velocity", "signals/coupling",
        "signals/energy", "signals/state", "samples/axis0", "samples/axis1", "signals/speed/axis0",
        "signals/speed/axis1", "signals/world", "plane/world/proxy", "plane/device/end_effector"}
    rec = read_recording(planar)
    assert rec.verified and rec.ticks == 300
    data = planar.read_bytes()
    values = rec.signals[entity][1][100:200, 4] if fmt == "<d" else rec.plane[entity][1][100:200, 0, 0]
    value = stored_once(data, rec, values, fmt)
    path = tmp_path / "flipped.rrd"
    path.write_bytes(flipped(data, value, fmt))
    with pytest.raises(ReplayError, match=f"the block of ticks 100 to 199 fails its integrity check in {entity}"):
        read_recording(path)


def test_a_sidecar_that_lies_is_named_with_the_file(wall, tmp_path):
    """Its size is not a flush's: the prefix does not read either, and the one line names the
    user's file and the sidecar, no temporary copy."""
    size, ticks = wall.flushes[2]
    torn = tmp_path / "torn.rrd"
    torn.write_bytes(wall.path.read_bytes()[:size + 5000])
    sidecar = sidecar_path(torn)
    sidecar.write_text(f"{size - 1000} {ticks}\n")
    with pytest.raises(ReplayError) as caught:
        read_recording(torn)
    message = str(caught.value)
    assert message.startswith(f"{torn}: does not read whole, nor do the {size - 1000} bytes its sidecar {sidecar} "
                              "names: not a readable Rerun recording (")
    assert set(re.findall(r"/[^\s:;()]+", message)) == {str(torn), str(sidecar)}


def without_event_key(rec, key: str) -> Callable[[rr.RecordingStream], None]:
    def add(stream: rr.RecordingStream) -> None:
        for event in rec.events:
            stream.set_time("tick", sequence=event["onset_tick"])
            stream.log("events/contacts", rr.AnyValues(**{k: v for k, v in event.items() if k != key}))

    return add


def without_property_key(rec, name: str, key: str) -> Callable[[rr.RecordingStream], None]:
    table = {"run": rec.run, "config": rec.config, "estimator_setup": rec.setup}[name]
    return lambda stream: stream.send_property(name, rr.AnyValues(**{k: v for k, v in table.items() if k != key}))


@pytest.mark.parametrize(("entity", "edit", "message"), [
    ("/__properties/run", lambda rec: without_property_key(rec, "run", "scene"),
     "not a complete haptics run recording (no run.scene in it)"),
    ("/__properties/config", lambda rec: without_property_key(rec, "config", "simulation.tick_s"),
     "not a complete haptics run recording (no config.simulation.tick_s in it)"),
    ("/__properties/estimator_setup", lambda rec: without_property_key(rec, "estimator_setup", "inertia_kgm2"),
     "not a complete haptics run recording (no estimator_setup.inertia_kgm2 in it)"),
    ("/__properties/run", lambda rec: lambda s: s.send_property("run", rr.AnyValues(**{**rec.run,
                                                                                       "velocity": pa.array([7])})),
     "its property run.velocity is 7, expected a non-empty string"),
    ("/__properties/run", lambda rec: lambda s: s.send_property("run", rr.AnyValues(**{**rec.run,
                                                                                       "estimators": "current"})),
     "signals/speed carries 13 series, expected 2 (the true speed and the run's 1 estimators')"),
    ("/events/contacts", lambda rec: without_event_key(rec, "peak_torque_Nm"), "contact event 0 has no peak_torque_Nm"),
])
def test_a_recording_lacking_what_replay_reads_is_one_line_naming_it(wall, tmp_path, capsys, entity, edit, message):
    """Each was a traceback (a KeyError, an IndexError) or, for the estimators' setup, a silent
    default; replay and export now say what is missing in one line. The files have no checks (as
    another tool, or an earlier haptics, writes them): the checks would call them corrupt first."""
    rec = read_recording(wall.path)
    path = rewrite(wall.path, tmp_path / "hostile.rrd", lambda c: c.entity_path != entity and (
        "integrity" not in c.entity_path), edit(rec))
    line = replay_line(capsys, "replay", str(path), "--estimator", "encoder")
    assert line.startswith(f"haptics: error: {path}: ") and message in line, line
    assert replay_line(capsys, "export", str(path), "--to", str(tmp_path / "out.csv")) == line


def test_an_event_asked_of_a_recording_without_contacts_says_it_has_none(planar, capsys):
    assert read_recording(planar).events == []  # 0.3 s of the planar wall: no contact yet
    line = replay_line(capsys, "replay", str(planar), "--event", "0")
    assert line == f"haptics: error: event = 0: expected no --event: {planar} has no contact events\n"
