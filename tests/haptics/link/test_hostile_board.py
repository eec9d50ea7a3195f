"""The host against hostile boards: a scripted board on a real pseudo-terminal, in a thread, that
speaks the protocol's own codec for the handshake and then behaves badly (falls silent, sends
garbage, stops reading, runs its clock backwards, restarts, says impossible things in INFO).
Whatever the board does, the run takes its ticks' time, the loop never raises, a sample that
cannot be trusted is refused through the fault policy, and the summary says what was lost."""

from __future__ import annotations

import contextlib
import math
import os
import select
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from estimation import ConfigError
from haptics.cli.main import main
from haptics.link import protocol as p
from haptics.link.emulator import BoardEmulator
from haptics.link.stats import LinkEvent
from haptics.loop.params import LoopParams
from haptics.loop.safety import Fault, SafetyParams
from haptics.scenarios.board import link_loop
from haptics.scenarios.catalog import scenario

WALL = scenario("wall")
#: The INFO of the wall's emulated board: the configured device, so the handshake passes.
INFO = BoardEmulator(WALL.device, rng=np.random.default_rng(0)).info
#: Current and voltage codes of zero A and zero V on that board.
ZERO = (round(-INFO.current_offset_A[0] / INFO.current_scale_A[0]),
        round(-INFO.voltage_offset_V[0] / INFO.voltage_scale_V[0]))
PERIOD_US = INFO.period_us
#: Encoder counts of the handle 20 mrad into the wall (at 0.3 rad): the wall pushes back with 20 mN m.
IN_WALL = round(0.32 * WALL.device.mechanism.transmission_ratio * INFO.counts_per_rev[0] / (2 * math.pi))


def status(tick: int, t_us: int, counts: int = 0) -> bytes:
    """A plausible STATUS frame of board tick ``tick`` at board time ``t_us``: the handle at rest
    at ``counts``, no current."""
    return p.encode_frame(p.MessageType.STATUS, tick, p.encode_status(t_us, 0, 0, [(counts, *ZERO, 0, 0)]))


@dataclass
class Script:
    """What the board does: ``frame(tick)`` is what it sends on each tick after the connect
    handshake (``b""``: nothing; ticks count from the last HELLO with RESTART); ``answers``: how
    many HELLOs it answers (``None``: all); ``deaf``: it reads nothing once it has answered them;
    ``restart_at``: on that tick it goes away (its pseudo-terminal closed) and comes back as a
    new board, its ticks and clock from zero, on a new pseudo-terminal behind the same link path;
    ``info``: INFO's payload."""

    frame: Callable[[int], bytes]
    answers: int | None = None
    deaf: bool = False
    restart_at: int = -1
    info: bytes = p.encode_info(INFO)


class HostileBoard:
    """A scripted board on a pseudo-terminal behind ``link`` (a symbolic link, as ``haptics
    emulate --link`` keeps one), ticking at its period in a thread of its own."""

    def __init__(self, link: Path, script: Script) -> None:
        self.link, self.script = link, script
        self.hellos = 0
        self._stop = threading.Event()
        self._master = -1

    def __enter__(self) -> HostileBoard:
        self._plug()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5)
        self._unplug()
        self.link.unlink(missing_ok=True)

    def _plug(self) -> None:
        self._master, self._slave = os.openpty()
        tty.setraw(self._master)
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.link.unlink(missing_ok=True)
        self.link.symlink_to(os.ttyname(self._slave))

    def _unplug(self) -> None:
        for fd in (self._master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    def _serve(self) -> None:
        parser, script = p.FrameParser(), self.script
        tick = 0
        deadline = time.perf_counter()
        while not self._stop.is_set():
            deadline += PERIOD_US * 1e-6
            while (left := deadline - time.perf_counter()) > 0:
                if script.deaf and self.hellos == script.answers:
                    time.sleep(left)
                    break
                if not select.select([self._master], [], [], left)[0]:
                    break
                with contextlib.suppress(OSError):
                    parser.feed(os.read(self._master, 4096))
                while (frame := parser.next_frame()) is not None:
                    if frame.kind != p.MessageType.HELLO or self.hellos == script.answers:
                        continue
                    self.hellos += 1
                    if p.HELLO.unpack(frame.payload)[1] & p.RESTART:
                        tick = 0
                    os.write(self._master, p.encode_frame(p.MessageType.INFO, tick, script.info))
            if not self.hellos:
                continue
            if tick == script.restart_at:
                self._unplug()
                time.sleep(0.05)  # the board reboots
                self._plug()
                parser, tick, script.restart_at = p.FrameParser(), 0, -1
            with contextlib.suppress(OSError):  # a full buffer: the frame is lost, as on a board
                os.write(self._master, script.frame(tick))
            tick += 1


def silent(tick: int) -> bytes:
    return b""


def garbage(tick: int) -> bytes:
    # bytes without a sync word (0xAA never comes): no frame can be cut out of them
    return np.random.default_rng(tick).integers(0, 0xAA, 28, dtype=np.uint8).tobytes()


def streaming(tick: int) -> bytes:
    return status(tick, tick * PERIOD_US)


def run_on(board: HostileBoard, duration_s: float):
    """The wall's loop on ``board`` for ``duration_s``: its result and the run's wall-clock time (reset included)."""
    loop = link_loop(WALL, str(board.link), LoopParams(shadows=()), config=WALL.device)
    try:
        start = time.perf_counter()
        r = loop.run(duration_s)
        return r, time.perf_counter() - start
    finally:
        loop.device.close()


@pytest.mark.parametrize(("script", "kind"), [
    (Script(silent), "silent: answers every HELLO, sends nothing"),
    (Script(garbage), "noisy: answers every HELLO, then only garbage bytes"),
    (Script(streaming, answers=1, deaf=True), "deaf: reads nothing after the first handshake, streams STATUS"),
], ids=["silent", "noisy", "deaf"])
def test_a_board_that_handshakes_and_then_sends_no_valid_frame_costs_the_run_its_duration(
        tmp_path, script, kind):
    """0.5 s of ticks take 0.5 s (on the old host, 1.6 s: each tick waited its 3 ms timeout; a
    deaf board cost a 1 s wait for the restart's answer too). The torque is zero throughout
    (held for 5 late ticks, then stale, then the board lost after 0.25 s without a valid frame)."""
    with HostileBoard(tmp_path / "board", script) as board:
        r, elapsed = run_on(board, 0.5)
    # the reset's wait for an answer (at most lost_after_s, 0.25 s, for the deaf board) and the
    # first timeout (3 ms) aside, the ticks are held to the 1 ms period (a loaded machine's own
    # delays are within the 0.45 s left)
    assert r.ticks == 500 and elapsed < 0.5 + 0.25 + 0.45, (kind, elapsed)
    link = r.summary()["link"]
    assert link["frames"] == 0 and link["silent_from_tick"] == 0, kind
    assert np.all(r.columns["tau_Nm"] == 0.0)
    event = r.columns["link_event"]
    assert set(np.unique(event)) <= {LinkEvent.TIMEOUT, LinkEvent.DISCONNECTED}
    if not script.deaf:
        # lost 0.25 s of the host's time after the restart's handshake: at most 250 ticks (fewer
        # when the first tick came late or the host was slow), after the late and stale ticks;
        # then HELLO every 0.1 s, answered
        first_lost = int(np.flatnonzero(event == LinkEvent.DISCONNECTED)[0])
        assert 5 < first_lost <= 251 and link["disconnects"] >= 1 and link["reconnects"] >= 1, first_lost


def test_a_board_that_stops_reading_mid_run_is_lost_when_the_port_is_full_and_never_blocks_the_host(tmp_path):
    """The board answers the run's restart, streams its frames and reads nothing more. The host's
    commands (12 bytes each, one a tick) fill the pseudo-terminal's 20 kB in some 1.7 s; the
    write that does not complete within write_timeout_s (10 ms) is a lost port: zero torque,
    the device lost, and no write after it waits (HELLO goes out only when the port takes it)."""
    with HostileBoard(tmp_path / "board", Script(streaming, answers=2, deaf=True)) as board:
        r, _ = run_on(board, 2.0)
    link = r.summary()["link"]
    event = r.columns["link_event"]
    lost = np.flatnonzero(event == LinkEvent.DISCONNECTED)
    # lost once, when the port is full (one command a tick: at about tick 1700), and down to the
    # end: the run says so
    assert link["disconnects"] == 1 and link["reconnects"] == 0 and 1400 < lost[0] < 1900, lost[0]
    assert np.array_equal(lost, np.arange(lost[0], 2000)) and link["silent_from_tick"] == lost[0]
    assert np.all(r.fault_code[lost] == Fault.DEVICE_LOST) and np.all(r.columns["tau_Nm"][lost] == 0.0)


def test_the_command_line_says_a_silent_board_lost_the_run_and_exits_3(tmp_path, capsys):
    with HostileBoard(tmp_path / "board", Script(silent)):
        code = main(["run", "wall", "--device", f"serial:{tmp_path / 'board'}", "--duration", "0.3", "--shadow",
                     "none"])
    out = capsys.readouterr().out.splitlines()
    assert code == 3 and out[0] == "LOST: the board sent no valid frame: nothing was rendered"


def test_a_board_that_goes_silent_mid_run_is_said_lost_from_that_tick(tmp_path, capsys):
    """Frames for 200 ticks, then nothing: the run's last 300 ticks had no fresh frame."""
    with HostileBoard(tmp_path / "board", Script(lambda tick: streaming(tick) if tick < 200 else b"")):
        code = main(["run", "wall", "--device", f"serial:{tmp_path / 'board'}", "--duration", "0.5", "--shadow",
                     "none"])
    first = capsys.readouterr().out.splitlines()[0]
    # the host's tick after the last frame is at most the board's 200 (fewer when a loaded host
    # skipped frames: it takes the newest)
    assert code == 3 and first.startswith("LOST: the board sent no valid frame from tick "), first
    silent_from = int(first.split("from tick ")[1].split()[0])
    assert 1 <= silent_from <= 210 and first.endswith(f"({500 - silent_from} ticks): nothing was rendered from "
                                                       "then on"), first


@pytest.mark.parametrize(("field", "value", "message"), [
    ("current_lsb_A", 0.0, "board INFO current_lsb_A = 0.0: expected a current command LSB > 0 A"),
    ("current_lsb_A", -0.5, "board INFO current_lsb_A = -0.5"),
    ("current_lsb_A", math.nan, "board INFO current_lsb_A = nan"),
    ("current_lsb_A", 10.0, "board INFO current_lsb_A = 10.0: expected a current command LSB > 0 A and at most "
                            "the board's current limit (3 A)"),
    ("supply_V", math.inf, "board INFO supply_V = inf: expected a finite number > 0 (V)"),
    ("period_us", 0, "board INFO period_us = 0: expected a frame period of at least 1 us"),
    ("watchdog_ms", 0, "board INFO watchdog_ms = 0: expected a watchdog of at least 1 ms"),
    ("drive", 7, "board INFO drive = 7: expected 1 (duty) or 2 (current)"),
    ("counts_per_rev", (0,), "board INFO counts_per_rev[0] = 0: expected at least 1 count per revolution"),
    ("current_scale_A", (0.0,), "board INFO current_scale_A[0] = 0.0: expected a finite nonzero number"),
    ("voltage_scale_V", (math.inf,), "board INFO voltage_scale_V[0] = inf: expected a finite nonzero number"),
    ("current_offset_A", (math.nan,), "board INFO current_offset_A[0] = nan: expected a finite number"),
])
def test_an_impossible_board_info_is_refused_at_the_handshake_naming_its_field(tmp_path, capsys, field, value,
                                                                                message):
    """The old host took INFO as it came: an LSB of 0 was a ZeroDivisionError (a traceback), a NaN
    scale NaN currents, a period of 0 a mismatch against the configured tick."""
    with HostileBoard(tmp_path / "board", Script(streaming, info=p.encode_info(INFO._replace(**{field: value})))):
        code = main(["run", "wall", "--device", f"serial:{tmp_path / 'board'}", "--duration", "0.1"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith(f"haptics: error: {message}") and err.count("\n") == 1, err


def test_an_info_whose_axis_count_is_not_its_length_is_refused_naming_it(tmp_path):
    two = INFO._replace(axes=2, **{name: getattr(INFO, name) * 2 for name in (
        "counts_per_rev", "current_scale_A", "current_offset_A", "voltage_scale_V", "voltage_offset_V")})
    payload = bytearray(p.encode_info(two))
    payload[1] = 1  # says 1 axis, holds 2
    with HostileBoard(tmp_path / "board", Script(streaming, info=bytes(payload))) as board, pytest.raises(
            ConfigError, match=r"^board INFO axes = 1: expected 2, the axes its 62 bytes hold$"):
        link_loop(WALL, str(board.link), LoopParams(shadows=()), config=WALL.device)


def backwards_after(n: int) -> Callable[[int], bytes]:
    """Frames of the handle in the wall whose clock goes forward for ``n`` ticks, then back by a
    period every tick."""
    return lambda tick: status(tick, (min(tick, n) - max(0, tick - n)) * PERIOD_US, IN_WALL)


def test_a_board_clock_running_backwards_is_refused_not_taken_as_4295_s_per_tick(tmp_path):
    """The old host read each backward step as a forward one of 2^32 us less a period (4295 s):
    the loop's time leapt by 71 minutes a tick, without a fault. Each such frame is now refused
    (``clock step``): the tick keeps the last sample, a late one for the safety (held for 5
    ticks), then a stale one: zero torque, where the wall pushed back with 20 mN m; the loop's
    time never goes past the board's last good time."""
    with HostileBoard(tmp_path / "board", Script(backwards_after(100))) as board:
        r, _ = run_on(board, 0.3)
    link = r.summary()["link"]
    t = r.columns["t_s"]
    assert t.max() < 0.2 and np.all(np.diff(t) >= 0.0)  # the board's good frames ended at 0.1 s
    event, code, tau = r.columns["link_event"], r.fault_code, r.columns["tau_Nm"]
    refused = np.flatnonzero(event == LinkEvent.CLOCK_STEP)
    # the good frames took the first 100 ticks (fewer on a loaded host, which skips frames)
    first = int(refused[0])
    assert 1 <= first <= 101 and refused.size >= 50 and link["clock_steps"] >= refused.size, first
    assert {"kind": "clock step", "tick": first} in link["events"]
    # no fresh frame from then on (the board lost 0.25 s after its last good frame)
    assert set(event[first:].tolist()) <= {LinkEvent.CLOCK_STEP, LinkEvent.TIMEOUT, LinkEvent.DISCONNECTED}
    assert tau[first - 1] != 0.0  # the wall pushed back until then (ramping in over the first 100 ticks)
    # the fault policy on the refused ticks: late (held through) for max_hold_s, then stale: zero
    # torque (a loaded machine may add overruns, faults of the loop's own), then the board lost
    held = round(SafetyParams().max_hold_s / r.dt_s)
    late, stale = code[first:first + held], code[first + held:]
    assert set(late.tolist()) <= {Fault.LATE_SAMPLE, Fault.OVERRUNS} and late[0] == Fault.LATE_SAMPLE
    assert set(stale.tolist()) <= {Fault.STALE_SAMPLE, Fault.DEVICE_LOST, Fault.OVERRUNS}
    assert stale[0] == Fault.STALE_SAMPLE and np.all(tau[first + held:] == 0.0)


def test_a_clock_that_wraps_at_2_to_the_32_goes_on_and_a_single_leap_costs_one_frame(tmp_path):
    """A real wrap: the clock starts 50 ms before 2^32 and goes on through it, a period a frame:
    no frame refused, the loop's time a millisecond a tick across it (the rule's other side:
    a forward difference modulo 2^32 of one period). A single leap of 10 s forward: one frame
    refused, the next taken with one period of the loop's time."""
    start = 2**32 - 50_000

    def frame(tick: int) -> bytes:
        return status(tick, start + tick * PERIOD_US + (10_000_000 if tick >= 150 else 0))

    with HostileBoard(tmp_path / "board", Script(frame)) as board:
        r, _ = run_on(board, 0.3)
    link = r.summary()["link"]
    fresh = ~np.isin(r.columns["link_event"], [LinkEvent.TIMEOUT, LinkEvent.CLOCK_STEP])
    steps = np.diff(r.columns["t_s"][fresh])
    assert link["clock_steps"] == 1 and link["frames"] + link["timeouts"] + 1 == r.ticks
    # a loaded host skips frames (behind): steps are whole periods, never the leap
    assert np.allclose(steps, np.round(steps / 1e-3) * 1e-3, atol=1e-9) and steps.min() > 0.0 and steps.max() < 1.0
    assert 0.29 < r.columns["t_s"][-1] - start * 1e-6 < 1.0


def test_link_statistics_survive_a_board_that_restarts_mid_run(tmp_path):
    """The board goes away at tick 300 and comes back as a new board (ticks and clock from 0,
    sequence numbers from 0), as a restarted emulator does. The old host counted the sequence
    number's fall back to 0 as 65,236 frames lost (99 %); the reconnection is a new handshake:
    the sequence is taken afresh, and frames lost count only frames missing on the wire (none)."""
    with HostileBoard(tmp_path / "board", Script(streaming, restart_at=300)) as board:
        r, _ = run_on(board, 0.8)
    link = r.summary()["link"]
    assert board.hellos >= 3  # connect, restart, reconnection
    assert link["disconnects"] == 1 and link["reconnects"] == 1
    assert link["frames_lost"] == 0 and link["lost_pct"] == 0.0 and link["gaps"] == 0
    # the new board's first frame steps its clock back: refused once, then its frames are taken
    assert link["clock_steps"] == 1 and link["frames"] > 400
    assert link["silent_from_tick"] is None


def test_a_frame_lost_to_a_crc_error_is_a_crc_error_even_when_its_bytes_came_with_the_frame_before(tmp_path):
    """The board sends its frame of tick 100 and a corrupted frame of tick 101 in one write, then
    102 on: the tick that takes 100 reads the corrupted bytes too, and the gap found at 102 is
    still the CRC error's (the parser's count is kept with each frame, not read per tick)."""

    def corrupt_after_100(tick: int) -> bytes:
        if tick == 100:
            bad = bytearray(streaming(101))
            bad[8] ^= 0xFF  # a payload byte: the CRC fails
            return streaming(100) + bytes(bad)
        return b"" if tick == 101 else streaming(tick)

    with HostileBoard(tmp_path / "board", Script(corrupt_after_100)) as board:
        r, _ = run_on(board, 0.3)
    link = r.summary()["link"]
    kinds = [e["kind"] for e in link["events"]]
    assert link["crc_errors"] == 1 and link["frames_lost"] == 1
    assert "crc error" in kinds and "gap" not in kinds, kinds
