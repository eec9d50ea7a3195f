"""The loop over a device link: a board emulator in its own process on a pseudo-terminal, a
:class:`SerialDevice` talking to it through pyserial; clean runs, injected faults, the command line."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from estimation import ConfigError
from haptics.cli.main import main
from haptics.device.sensors import EncoderParams
from haptics.link.emulator_process import EmulatorProcess
from haptics.link.host import SerialDevice
from haptics.link.stats import LinkEvent
from haptics.loop.params import LoopParams
from haptics.loop.rotary import HapticLoop
from haptics.loop.safety import Fault, SafetyParams
from haptics.scenarios.board import link_loop
from haptics.scenarios.catalog import scenario
from scenes import Wall

WALL = scenario("wall")
#: The board keeps its clock on a loaded machine as its timer interrupt would (if permitted).
PRIORITY = ("--rt-priority", "10", "--rt-best-effort")


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    """One clean emulated wall board for the module (each run restarts it at its handshake)."""
    with EmulatorProcess("wall", link_path=tmp_path_factory.mktemp("link") / "board", extra=PRIORITY) as emulator:
        yield emulator


def test_handshake_then_two_seconds_at_1kHz_with_under_half_a_percent_lost(board):
    loop = link_loop(WALL, board.port, LoopParams(shadows=()), config=WALL.device)
    try:
        info = loop.device.info
        assert (info.version, info.axes, info.period_us, info.counts_per_rev) == (1, 1, 1000, (4096,))
        r = loop.run(2.0)
    finally:
        loop.device.close()
    link = r.summary()["link"]
    assert r.ticks == 2000 and r.timing["mode"] == "board"
    # each tick took a frame or waited out the timeout (3 ms: the board fell behind its clock)
    assert link["frames"] + link["timeouts"] == 2000
    assert link["lost_pct"] < 0.5
    assert link["crc_errors"] == 0 and link["disconnects"] == 0
    # the board's clock is its tick: fresh samples are 1 ms apart, or a whole number of ms after a fault
    fresh = r.columns["link_event"] == LinkEvent.NONE
    steps = np.diff(r.columns["t_s"][fresh])
    assert np.allclose(steps, np.round(steps / 1e-3) * 1e-3, atol=1e-9) and steps.min() > 0.5e-3
    # the scripted hand presses into the wall once in 2 s (onset at tick 611 on the simulated
    # device): the wall pushes back with the simulated device's tens of mN m
    # (never more than the driver's current limit through K and the ratio: 70.2 mN m)
    device = WALL.device
    ratio_K = device.mechanism.transmission_ratio * device.motor.torque_constant_NmA
    limit = device.driver.current_limit_A * ratio_K
    assert r.contacts.events and 0.03 < r.summary()["contacts"]["peak_torque_Nm"] <= limit * (1 + 1e-12)
    # every command carried the loop's torque: a tick's command is its torque through N K
    cmd = r.columns["command"]
    assert np.allclose(cmd, r.columns["tau_Nm"] / ratio_K, rtol=1e-12)
    # every command was acknowledged: at least one latency per tick that wrote one
    assert link["latency_us"]["median"] > 0


def test_injected_corruption_drop_stall_and_unplug_are_each_detected_and_handled_by_the_fault_policy(tmp_path):
    """The board corrupts its frame of tick 100, drops 200's, stalls 20 ms at 300 and is unplugged
    for 0.2 s at 400; the contact comes at about tick 611 and lasts 0.77 s."""
    inject = "corrupt@100,drop@200,stall@300:0.02,unplug@400:0.2"
    with EmulatorProcess("wall", link_path=tmp_path / "board", inject=inject, extra=PRIORITY) as faulty:
        loop = link_loop(WALL, faulty.port, LoopParams(shadows=()), config=WALL.device)
        try:
            r = loop.run(1.6)
        finally:
            loop.device.close()
    link = r.summary()["link"]
    kinds = [e["kind"] for e in link["events"]]
    assert r.ticks == 1600  # the loop went on through all of it
    # the first frame lost is the corrupted one (a loaded machine may add a timeout anywhere)
    assert link["crc_errors"] == 1 and next(k for k in kinds if k in ("gap", "crc error")) == "crc error"
    assert {"gap", "timeout", "disconnected"} <= set(kinds)
    assert link["disconnects"] == 1 and link["reconnects"] == 1
    # lost: the corrupted frame, the dropped one and 20 of the stall; not the 200 the board sent
    # while unplugged: the reconnection is a new handshake, the sequence taken afresh
    assert 22 <= link["frames_lost"] < 150
    # the fault policy: a tick with the board gone wrote zero torque, a device-lost fault; a tick
    # whose frame did not come in time is a late sample, held through for at most max_hold_s (5
    # ticks), then a stale one (zero torque); after a gap the fresh frame is taken, no fault
    event, code = r.columns["link_event"], r.fault_code
    lost, timeout = event == LinkEvent.DISCONNECTED, event == LinkEvent.TIMEOUT
    assert np.all(r.columns["tau_Nm"][lost] == 0.0) and np.all(code[lost] == Fault.DEVICE_LOST)
    # (on a loaded machine the loop may also see overruns: faults of its own, not the link's)
    assert set(code[timeout].tolist()) <= {Fault.LATE_SAMPLE, Fault.STALE_SAMPLE, Fault.OVERRUNS}
    # each run of timeouts (the 20 ms stall, the board's restart): the first five held, the rest stale
    held = round(SafetyParams().max_hold_s / r.dt_s)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], timeout.astype(int), [0]])))
    for start, end in zip(edges[::2], edges[1::2], strict=True):
        for k in range(start, end):
            expected = Fault.LATE_SAMPLE if k - start < held else Fault.STALE_SAMPLE
            assert code[k] in (expected, Fault.OVERRUNS), (k, start, end, code[k])
    assert edges.size >= 2
    assert np.all(r.columns["tau_Nm"][code == Fault.STALE_SAMPLE] == 0.0)
    stale_or_late = {k for k, f in r.faults if f in (Fault.STALE_SAMPLE, Fault.LATE_SAMPLE)}
    assert stale_or_late <= set(np.flatnonzero(timeout))
    gaps = np.flatnonzero((event == LinkEvent.GAP) | (event == LinkEvent.CRC_ERROR))
    assert gaps.size and np.all(np.isin(code[gaps], [Fault.NONE, Fault.OVERRUNS]))
    # after the reconnection the frames are fresh again (but for a late one on a loaded machine)
    # and the wall renders the contact
    back = np.flatnonzero(event == LinkEvent.DISCONNECTED).max() + 1
    # (a "behind" tick took a fresh frame, the newest of several that had queued up)
    assert np.mean(~np.isin(event[back:], [LinkEvent.TIMEOUT, LinkEvent.DISCONNECTED])) > 0.95
    assert np.abs(r.columns["tau_Nm"][back:]).max() > 0.03


def test_a_dropped_frame_inside_each_contact_leaves_the_contacts_as_deep_as_in_simulation(tmp_path):
    """The board drops one frame inside each of the wall's two contacts (board ticks 700 and 2700):
    the host holds the last rendering through the late tick, and each contact's deepest
    penetration is within 10 % of the simulated run's (51.3 and 52.8 mrad, the hand's 50 mrad
    static balance plus its overshoot). 10 %: the board's noise is its own and a loaded host
    skips a frame now and then (the tick after takes the newest), each a tick of torque held on a
    position a tick old, against a 1 ms period that a 0.5 Hz push crosses in a few microradians."""
    simulated = WALL.loop(LoopParams(shadows=()), seed=0).run(4.0)
    sim_depths = [e.max_depth_rad for e in simulated.contacts.events]
    assert len(sim_depths) == 2
    with EmulatorProcess("wall", link_path=tmp_path / "board", inject="drop@700,drop@2700", extra=PRIORITY) as faulty:
        loop = link_loop(WALL, faulty.port, LoopParams(shadows=()), config=WALL.device)
        try:
            r = loop.run(4.0)
        finally:
            loop.device.close()
    assert r.summary()["link"]["frames_lost"] >= 2
    # the host's 4000 ticks may span more of the board's time than 4 s (skipped frames): the two
    # contacts are the first two. A contact in which the torque was cut for the machine's own
    # reasons (a descheduled emulator: six late frames in a row, a stale sample; or overruns) is
    # no measure of the dropped frame: it is left out, and a run where both were is skipped
    events = r.contacts.events[:2]
    assert len(events) == 2
    cut = (r.fault_code == Fault.STALE_SAMPLE) | (r.fault_code == Fault.OVERRUNS)
    kept = [(e.max_depth_rad, sim) for e, sim in zip(events, sim_depths, strict=True)
            if not cut[e.onset_tick:(e.release_tick or r.ticks) + 1].any()]
    if not kept:
        pytest.skip("the loaded machine cut the torque in both contacts (stale samples or overruns)")
    assert [d for d, _ in kept] == pytest.approx([sim for _, sim in kept], rel=0.10)


def test_a_board_that_is_not_the_configured_device_is_refused(board):
    other = dataclasses.replace(WALL.device, encoder=EncoderParams(counts_per_rev=2048))
    with pytest.raises(ConfigError, match=r"encoder\.counts_per_rev = 2048: expected the board's 4096"):
        SerialDevice(board.port, other)


def test_no_board_on_the_port_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match=r"device = 'serial:.*nothing': expected a serial port that opens"):
        SerialDevice(str(tmp_path / "nothing"), WALL.device)


def test_a_two_axis_board(tmp_path):
    with EmulatorProcess("wall", extra=("--axes", "2", *PRIORITY)) as two:
        dev = SerialDevice(two.port, WALL.device)
        try:
            assert dev.n_joints == 2 and dev.info.axes == 2
            dev.link.start(300)
            dev.reset()
            for _ in range(300):
                samples = dev.read()
                dev.write([1.0, -1.0])
            with pytest.raises(ConfigError, match="joints = 2"):
                HapticLoop(dev, WALL.device, Wall(WALL.device.simulation.tick_s))
        finally:
            dev.close()
    # each current sensor reads its own axis's 1 A (to its noise, 19 mA rms, and the ADC's 6.6 mA)
    assert samples[0].current_A == pytest.approx(1.0, abs=0.1) and samples[1].current_A == pytest.approx(-1.0, abs=0.1)
    # the hand holds both handles with the same spring while the motors push them apart: each
    # deflects K i / k (settled: the hand's b / k is 4 ms); Coulomb friction and a count of
    # quantisation are within the 25 %
    m, hand = WALL.device.motor, WALL.device.hand
    apart = 2 * m.torque_constant_NmA * 1.0 / hand.stiffness_Nm_rad * 4096 / (2 * np.pi)
    assert samples[0].counts - samples[1].counts == pytest.approx(apart, rel=0.25)
    assert dev.link.frames >= 290


def test_command_line_run_over_the_link(board):
    out = subprocess.run([sys.executable, "-m", "haptics", "run", "wall", "--device", f"serial:{board.port}",
                          "--duration", "1", "--shadow", "none", "--json"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["ticks"] == 1000 and summary["timing"]["mode"] == "board"
    assert summary["link"]["frames"] >= 990 and "velocity_error_rad_s" not in summary


@pytest.mark.parametrize(("args", "message"), [
    (["--device", "usb"], "device = 'usb': expected sim or serial:PORT"),
    (["--device", "serial:/nonexistent/port"], "device = 'serial:/nonexistent/port': expected a serial port"),
    (["--clock", "board"], "clock = 'board': expected a device with its own clock"),
])
def test_command_line_bad_device_arguments(args, message, capsys):
    assert main(["run", "wall", "--duration", "0.01", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("haptics: error: ") and message in err and err.count("\n") == 1


@pytest.mark.parametrize(("args", "message"), [
    (["run", "planar-wall", "--device", "serial:/nonexistent/port"],
     "device = 'serial:/nonexistent/port': expected sim for planar-wall: a board runs the rotary scenes"),
    (["run", "planar-wall", "--clock", "board"], "clock = 'board': expected a device with its own clock"),
])
def test_a_planar_scene_is_refused_a_board_and_its_clock(args, message, capsys):
    """The board protocol's loop is the rotary one; the refusal comes before any port is opened."""
    assert main([*args, "--duration", "0.01"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("haptics: error: ") and message in err and err.count("\n") == 1


def test_a_run_over_the_link_records_its_link_statistics(board, tmp_path):
    from haptics.record.recorder import RecordingParams
    from haptics.record.replay import read_recording

    path = tmp_path / "link.rrd"
    loop = link_loop(WALL, board.port, LoopParams(shadows=()), config=WALL.device,
                     recording=RecordingParams(path=path))
    try:
        r = loop.run(1.0)
    finally:
        loop.device.close()
    assert not r.recording_error
    recording = read_recording(path)
    ticks, values = recording.signals["link"]
    assert np.array_equal(ticks, np.arange(1000))
    for j, name in enumerate(("link_event", "link_latency_us", "link_backlog")):
        assert np.array_equal(values[:, j], r.columns[name], equal_nan=True)
    assert recording.run["device"] == f"serial:{board.port}" and recording.ticks == 1000


def test_the_host_clock_can_pace_the_loop_over_the_link(board):
    """``clock="host"``: the wall clock paces the ticks, each takes the board's next frame."""
    loop = link_loop(WALL, board.port, LoopParams(shadows=(), realtime=True, clock="host"), config=WALL.device)
    try:
        r = loop.run(0.5)
    finally:
        loop.device.close()
    link = r.summary()["link"]
    assert r.ticks == 500 and r.timing["mode"] == "realtime"
    # every tick took a frame (the next, or the newest when it fell behind) or timed out
    assert link["frames"] + link["timeouts"] == 500 and link["frames"] > 400
    assert link["disconnects"] == 0 and link["crc_errors"] == 0
    # the pacer calibrates its wake-up (200 periods) before the board's restart, not after it:
    # the first tick takes one of the board's first frames, not the newest of 200 that piled up
    # meanwhile (a loaded machine's late start may leave a few)
    assert r.columns["link_backlog"][0] < 20, r.columns["link_backlog"][0]


def test_a_board_that_stops_never_blocks_the_host(tmp_path):
    """The board handshakes, then stops (SIGSTOP: it neither reads nor sends). Each tick waits a
    period for the frame that does not come (the first 3 ms), and 0.25 s after the last frame the
    board is lost: zero torque, the device lost, no more commands written (HELLO only when the
    port takes it), so no write blocks the loop (and ignores SIGINT and SIGTERM there). The run
    ends on time with exit status 3: the board sent no valid frame from about tick 300 on."""
    import json
    import signal
    import time

    with EmulatorProcess("wall", link_path=tmp_path / "board", extra=PRIORITY) as board:
        run = subprocess.Popen([sys.executable, "-m", "haptics", "run", "wall", "--device", f"serial:{board.port}",
                                "--duration", "2.5", "--shadow", "none", "--json", "--record",
                                str(tmp_path / "run.rrd")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            # "recording to" comes after the handshake, just before the first tick
            assert run.stderr.readline().startswith("recording to")
            time.sleep(0.3)
            board.proc.send_signal(signal.SIGSTOP)
            out, err = run.communicate(timeout=60)
        finally:
            board.proc.send_signal(signal.SIGCONT)
            if run.poll() is None:
                run.kill()
    assert run.returncode == 3, err
    summary = json.loads(out)
    assert summary["link"]["disconnects"] >= 1 and summary["link"]["silent_from_tick"] < 1000
    assert any(e["kind"] == "device lost" for e in summary["faults"]["events"]), summary["faults"]["events"][:3]
