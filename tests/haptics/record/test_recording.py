"""Recording to Rerun and replay: files read back with rerun.chunk.RrdReader."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from estimation import estimator_names
from haptics.loop.params import LoopParams
from haptics.record.layouts import SIGNALS
from haptics.record.recorder import RecordingParams, sidecar_path
from haptics.record.replay import ReplayError, read_recording, reestimate
from haptics.scenarios.catalog import scenario


def record(path: Path, duration: float = 4.0, flush_interval_s: float = 1.0):
    loop = scenario("wall").loop(recording=RecordingParams(path=path, flush_interval_s=flush_interval_s))
    return loop.run(duration)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "wall.rrd"
    return path, record(path)


def rows_per_entity(path: Path) -> dict[str, int]:
    rows: dict[str, int] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for chunk in RrdReader(path).stream():
            if not chunk.is_static:
                rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    return rows


def test_every_signal_has_one_row_per_tick(recorded):
    path, result = recorded
    rows = rows_per_entity(path)
    for entity in [*SIGNALS, "signals/speed"]:
        assert rows[f"/{entity}"] == result.ticks == 4000
    assert rows["/device/handle"] == 4000 // 10  # the pose, decimated to every 10 ticks
    assert rows["/events/contacts"] == len(result.contacts.events) == 2
    assert not sidecar_path(path).exists()  # closed cleanly


def test_recording_reads_back_with_a_footer_and_a_blueprint(recorded):
    path, _ = recorded
    reader = RrdReader(path)
    assert [s.application_id for s in reader.recordings()] == ["haptics"]
    assert reader.blueprints()
    store = reader.store()  # only a file closed with its footer has a store index
    assert store.summary()


def test_an_event_blueprint_selects_its_ticks(tmp_path):
    """What replay --event gives the viewer where a display exists: a blueprint file whose time
    panel selects the event."""
    from haptics.record.layouts import blueprint
    from haptics.record.recorder import APPLICATION_ID

    path = tmp_path / "event.rbl"
    blueprint((400, 1600)).save(APPLICATION_ID, path)
    reader = RrdReader(path)
    [store] = reader.blueprints()
    assert store.application_id == "haptics"
    column = "TimePanelBlueprint:time_selection"
    batches = [chunk.to_record_batch() for chunk in reader.stream(store=store) if chunk.entity_path == "/time_panel"]
    selections = [b.column(column).to_pylist() for b in batches if column in b.schema.names]
    assert selections == [[[{"min": 400, "max": 1600}]]]


def test_signals_and_properties_match_the_run(recorded):
    path, result = recorded
    rec = read_recording(path)
    assert rec.config["motor.resistance_ohm"] == 2.32 and rec.config["encoder.counts_per_rev"] == 4096
    assert rec.run["scene"] == "wall" and rec.estimators[0] == "current"
    np.testing.assert_array_equal(rec.signals["samples"][1][:, 1], result.counts)
    np.testing.assert_array_equal(rec.signals["signals/torque"][1][:, 1], result.columns["tau_Nm"])
    np.testing.assert_array_equal(rec.speed("true"), result.columns["true_speed_rad_s"])
    for name in rec.estimators:
        np.testing.assert_array_equal(rec.speed(name), result.speeds[name])


def test_contact_events_match_the_simulated_truth(recorded):
    path, result = recorded
    rec = read_recording(path)
    inside = result.columns["true_angle_rad"] > 0.3
    onsets = np.flatnonzero(inside[1:] & ~inside[:-1]) + 1
    assert len(rec.events) == len(onsets) == 2
    for event, onset in zip(rec.events, onsets, strict=True):
        # the encoder floors the angle: the loop sees the wall up to one count (1.5 mrad) late
        assert 0 <= event["onset_tick"] - onset <= 5
        assert event["peak_torque_Nm"] > 0 and event["max_depth_rad"] > 0.04
        assert event["error_rms.current"] > event["error_rms.encoder-filtered"]


@pytest.mark.parametrize("name", estimator_names())
def test_offline_reestimation_equals_the_live_estimate(recorded, name):
    """Bit for bit: the same estimator on the same float64 samples, and the same division by the ratio."""
    path, _ = recorded
    out = reestimate(read_recording(path), name)
    assert out["max_abs_difference_from_live_rad_s"] == 0.0
    assert len(out["events"]) == 2


def haptics(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "haptics", *args], capture_output=True, text=True, timeout=timeout)


def start_recording(path: Path, scene: str = "wall") -> subprocess.Popen:
    """``haptics run SCENE --realtime --record PATH`` for 30 s, in a subprocess, once its loop starts.

    The run is paced to the wall clock so that it is still under way when the test kills it; the
    rate need not be held (``--rt-best-effort``: a loaded machine's late wake-ups would refuse it,
    and the warnings that says so come before the loop's start)."""
    proc = subprocess.Popen([sys.executable, "-m", "haptics", "run", scene, "--realtime", "--rt-best-effort",
                             "--duration", "30", "--record", str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = [proc.stderr.readline()]
    while not lines[-1].startswith("recording to") and lines[-1].startswith("haptics: warning:") and len(lines) < 4:
        lines.append(proc.stderr.readline())
    assert lines[-1].startswith("recording to"), lines  # the loop is about to start
    return proc


def wait_for_block(path: Path, timeout: float = 30.0) -> None:
    """Until the recording's first block is complete (its sidecar exists), so the test does not
    depend on how fast a loaded machine runs the loop."""
    deadline = time.monotonic() + timeout
    while not sidecar_path(path).exists():
        assert time.monotonic() < deadline, "no block completed"
        time.sleep(0.05)


def killed_mid_second_block(path: Path, scene: str = "wall") -> int:
    """Record ``scene`` to ``path`` in a subprocess, SIGKILL it mid-way through its second block;
    the ticks its sidecar says were flushed (at least the first block's thousand)."""
    proc = start_recording(path, scene)
    wait_for_block(path)
    time.sleep(0.5)  # mid-way through the second block
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    flushed_ticks = int(sidecar_path(path).read_text().split()[1])
    assert flushed_ticks >= 1000
    return flushed_ticks


def test_sigkill_leaves_a_recording_readable_up_to_its_last_block(tmp_path):
    path = tmp_path / "killed.rrd"
    flushed_ticks = killed_mid_second_block(path)
    rec = read_recording(path)
    assert rec.ticks >= flushed_ticks
    for entity in SIGNALS:
        assert rec.signals[entity][0].shape[0] == rec.ticks
    np.testing.assert_array_equal(rec.signals["samples"][0], np.arange(rec.ticks))


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_and_sigint_flush_and_close_the_file(tmp_path, sig):
    path = tmp_path / "stopped.rrd"
    proc = start_recording(path)
    time.sleep(1.0)
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig
    stopped_at = int(out.split(" ticks")[0].split()[-1])  # "wall: 1.234 s, 1234 ticks, ..."
    assert not sidecar_path(path).exists()
    RrdReader(path).store()  # closed with its footer
    rec = read_recording(path)
    assert rec.ticks == stopped_at > 0


def test_a_torn_last_block_is_salvaged_from_the_sidecar(tmp_path, recorded):
    """A kill in the middle of writing a block: the file ends in a partial frame."""
    src, _ = recorded
    path = tmp_path / "torn.rrd"
    data = src.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # cut inside a frame
    with pytest.raises(ReplayError):
        read_recording(path)
    # the sidecar a running recording keeps names the last completed block's size
    good = tmp_path / "good_prefix.rrd"
    proc = start_recording(good)
    wait_for_block(good)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    size = int(sidecar_path(good).read_text().split()[0])
    torn = good.read_bytes()[:size] + data[len(data) // 2: len(data) // 2 + 5000]
    path.write_bytes(torn)
    sidecar_path(path).write_text(sidecar_path(good).read_text())
    rec = read_recording(path)
    assert rec.salvaged and rec.ticks == int(sidecar_path(good).read_text().split()[1])


def test_offline_reestimation_equals_the_live_estimate_across_faults(tmp_path):
    """Faulty ticks reset the live estimators; the replay does the same from the recorded fault codes."""
    from haptics.device.faults import FaultyDevice, Injection

    loop = scenario("wall").loop(recording=RecordingParams(path=tmp_path / "faults.rrd"))
    loop.device = FaultyDevice(loop.device, {700: Injection.CURRENT_SATURATED, 1500: Injection.NAN_CURRENT})
    result = loop.run(2.0)
    assert len(result.faults) == 2
    rec = read_recording(tmp_path / "faults.rrd")
    assert rec.faulty_samples().sum() == 2
    for name in rec.estimators:
        assert reestimate(rec, name)["max_abs_difference_from_live_rad_s"] == 0.0


KILL_MID_BLOCK = """
import os, signal, sys
import haptics.record.recorder as recording
from haptics.scenarios.catalog import scenario
send = recording.Recorder._send_part
def part(self, a, b, name):
    if a == 1000 and name == "signals/speed":  # the second block, half sent
        os.kill(os.getpid(), signal.SIGKILL)
    send(self, a, b, name)
recording.Recorder._send_part = part
scenario("wall").loop(recording=recording.RecordingParams(path=sys.argv[1])).run(4.0)
"""


def test_a_kill_in_the_middle_of_a_block_reads_back_to_the_last_whole_one(tmp_path):
    path = tmp_path / "half.rrd"
    proc = subprocess.run([sys.executable, "-c", KILL_MID_BLOCK, str(path)], capture_output=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL
    rec = read_recording(path)
    assert rec.ticks == 1000  # the first block; the second was cut before its speeds were sent
    for entity, (ticks, _) in rec.signals.items():
        if (entity.startswith("signals/") and entity != "signals/torque/contacts") or entity == "samples":
            np.testing.assert_array_equal(ticks, np.arange(1000))
    out = reestimate(rec, "encoder-filtered")
    assert out["max_abs_difference_from_live_rad_s"] == 0.0


@pytest.mark.parametrize("content", [b"not a rerun file at all" * 20, b""])
def test_replay_refuses_a_file_that_is_not_a_recording(tmp_path, content):
    path = tmp_path / "bad.rrd"
    path.write_bytes(content)
    proc = haptics("replay", str(path))
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"haptics: error: {path}: not a readable Rerun recording")
    assert proc.stderr.count("\n") == 1


def test_replay_refuses_a_truncated_file(tmp_path, recorded):
    src, _ = recorded
    path = tmp_path / "cut.rrd"
    path.write_bytes(src.read_bytes()[:300_000])
    proc = haptics("replay", str(path))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert "Traceback" not in proc.stderr and str(path) in proc.stderr


def test_replay_refuses_another_applications_recording(tmp_path):
    import rerun as rr

    path = tmp_path / "other.rrd"
    rec = rr.RecordingStream("someone-else")
    rec.save(str(path))
    rec.log("x", rr.Scalars(1.0))
    rec.disconnect()
    proc = haptics("replay", str(path))
    assert proc.returncode == 2
    assert proc.stderr == f"haptics: error: {path}: not a haptics recording (application someone-else)\n"


def test_replay_command_line(recorded):
    path, _ = recorded
    table = haptics("replay", str(path))
    assert table.returncode == 0 and "2 contact events" in table.stdout
    data = json.loads(haptics("replay", str(path), "--json", "--estimator", "encoder-filtered").stdout)
    assert [e["index"] for e in data["events"]] == [0, 1]
    assert data["reestimated"]["max_abs_difference_from_live_rad_s"] == 0.0
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    event = subprocess.run([sys.executable, "-m", "haptics", "replay", str(path), "--event", "1"],
                           capture_output=True, text=True, timeout=60, env=env)
    assert event.returncode == 0 and "no display here" in event.stdout and "tick 2611" in event.stdout
    # the viewer command it names works in a virtual environment, where no `rerun` is on PATH
    assert f"({sys.executable} -m rerun {path})" in event.stdout
    bad = haptics("replay", str(path), "--event", "7")
    assert bad.returncode == 2 and "event = 7: expected an event index from 0 to 1" in bad.stderr


def test_offline_reestimation_uses_the_recorded_estimator_parameters(tmp_path):
    """A run whose fused estimator is tuned away from its defaults replays bit for bit: the
    recording keeps every estimator's parameters and the replay builds it with them."""
    import dataclasses

    from estimation import FusedParams, make_estimator

    sc = scenario("wall")
    tuned = FusedParams(load_noise_Nm2_s=100 * FusedParams().load_noise_Nm2_s)
    config = dataclasses.replace(sc.device, estimators=sc.device.estimators.replaced({"fused": tuned}))
    sc.loop(LoopParams(shadows=("fused",)), config=config, recording=RecordingParams(path=tmp_path / "f.rrd")).run(1.0)
    rec = read_recording(tmp_path / "f.rrd")
    assert rec.config["estimators.fused.load_noise_Nm2_s"] == tuned.load_noise_Nm2_s
    assert reestimate(rec, "fused")["max_abs_difference_from_live_rad_s"] == 0.0
    ratio = rec.config["mechanism.transmission_ratio"]
    fused = make_estimator("fused", rec.estimator_setup())
    default = fused.estimate(rec.samples(), faulty=rec.faulty_samples()) / ratio
    assert not np.array_equal(default, rec.speed("fused"))  # the defaults would not have replayed it
