"""The board emulator, spoken to frame by frame over its pseudo-terminal: handshake, watchdog,
refused commands, ping, its command line, its link path, and its lifetime as a child process."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import serial

from estimation import ConfigError
from haptics.cli.main import main
from haptics.link import protocol as p
from haptics.link.emulator import BoardEmulator, BoardParams
from haptics.link.emulator_process import EmulatorProcess
from haptics.scenarios.catalog import scenario


class Client:
    """A bare host: frames out, frames in, nothing else."""

    def __init__(self, port: str) -> None:
        self.ser = serial.Serial(port, timeout=0)
        self.parser = p.FrameParser()
        self.seq = 0

    def send(self, kind: int, payload: bytes) -> None:
        self.ser.write(p.encode_frame(kind, self.seq, payload))
        if kind == p.MessageType.COMMAND:
            self.seq += 1

    def frame(self, kind: int, timeout_s: float = 1.0) -> p.Frame:
        deadline = time.monotonic() + timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            while (frame := self.parser.next_frame()) is not None:
                if frame.kind == kind:
                    return frame
            select.select([self.ser.fileno()], [], [], remaining)
            self.parser.feed(self.ser.read(max(1, self.ser.in_waiting)))
        raise AssertionError(f"no frame of type {kind:#x} within {timeout_s} s")

    def status(self) -> tuple[int, int, int, tuple]:
        """(board tick from its time, ack, flags, first axis) of the next STATUS frame."""
        payload = self.frame(p.MessageType.STATUS).payload
        t_us, ack, flags = p.STATUS_HEAD.unpack_from(payload)
        return t_us // 1000, ack, flags, p.STATUS_AXIS.unpack_from(payload, p.STATUS_HEAD.size)

    def restart(self) -> p.BoardInfo:
        self.ser.reset_input_buffer()
        self.parser.reset()
        self.send(p.MessageType.HELLO, p.HELLO.pack(p.PROTOCOL_VERSION, p.RESTART))
        return p.decode_info(self.frame(p.MessageType.INFO).payload)


@pytest.fixture(scope="module", params=[False, True], ids=["python", "firmware"])
def client(request):
    """A bare host on a board whose logic is the Python emulator's or the firmware's C core: the
    tests below hold for both, frame for frame."""
    with EmulatorProcess("wall", firmware=request.param, extra=("--rt-priority", "10", "--rt-best-effort")) as board:
        c = Client(board.port)
        yield c
        c.ser.close()


def amperes(info: p.BoardInfo, code: int) -> float:
    return info.current_offset_A[0] + info.current_scale_A[0] * code


def test_the_watchdog_turns_the_motor_off_when_the_host_stops_sending(client):
    info = client.restart()
    assert info.watchdog_ms == 50 and info.drive == p.DRIVE_CURRENT
    value = round(0.5 / info.current_lsb_A)
    # drive 0.5 A for 150 frames, one command per frame as a loop does
    for _ in range(150):
        _, _, flags, axis = client.status()
        client.send(p.MessageType.COMMAND, p.encode_command(p.ENABLE | p.KICK, [p.MODE_CURRENT], [value]))
    last = client.seq - 1
    assert flags & p.ENABLED and not flags & p.WATCHDOG
    assert amperes(info, axis[1]) == pytest.approx(0.5, abs=0.08)  # ACS712 noise 19 mA rms, 6.6 mA LSB
    # the host goes silent: find the first frame that applied the last command, then the trip
    while (s := client.status())[1] != last:
        pass
    acked = s[0]
    while not (s := client.status())[2] & p.WATCHDOG:
        assert s[2] & p.ENABLED
    # on the board's own clock (its tick, 1 ms): the last kick arrived during tick acked - 1 and
    # the command held from tick acked; the first tick that begins more than 50 ms after the kick,
    # acked + 50, runs with the motor off, and the frame sampled at its end is the first flagged
    assert s[0] - acked == info.watchdog_ms + 1
    currents = []
    for _ in range(20):
        _, _, flags, axis = client.status()
        assert flags & p.WATCHDOG and not flags & p.ENABLED
        currents.append(amperes(info, axis[1]))
    # zero current command: the drive's current settles within L/R = 0.1 ms; 20 readings of
    # 19 mA rms noise average within 15 mA (3.5 sigma)
    assert abs(sum(currents) / 20) < 0.015
    # the next kicking command clears it
    client.send(p.MessageType.COMMAND, p.encode_command(p.ENABLE | p.KICK, [p.MODE_CURRENT], [value]))
    while (s := client.status())[1] != client.seq - 1:
        pass
    assert s[2] & p.ENABLED and not s[2] & p.WATCHDOG


def test_a_command_of_the_wrong_drive_mode_is_refused(client):
    client.restart()
    client.send(p.MessageType.COMMAND, p.encode_command(p.ENABLE | p.KICK, [p.MODE_DUTY], [10000]))
    while (s := client.status())[1] != client.seq - 1:
        pass
    assert s[2] & p.BAD_COMMAND and not s[2] & p.WATCHDOG


def test_restart_zeroes_the_clock_and_ping_is_echoed(client):
    client.restart()
    tick, _, _, axis = client.status()
    assert tick == 0 and axis[0] == 0 and not axis[4] & p.EDGE_VALID
    client.send(p.MessageType.PING, p.PING.pack(0xC0FFEE))
    assert p.PING.unpack(client.frame(p.MessageType.PONG).payload) == (0xC0FFEE,)


@pytest.mark.parametrize(("args", "message"), [
    (["--inject", "melt@5"], "inject = 'melt@5': expected KIND@TICK[:SECONDS] with KIND one of corrupt, drop"),
    (["--inject", "drop@x"], "inject = 'drop@x': expected KIND@TICK[:SECONDS]: an integer tick"),
    (["--axes", "3"], "axes = 3: expected 1 or 2"),
    (["--watchdog-ms", "0"], "watchdog_s = 0.0: expected a number > 0"),
    (["--rt-priority", "120"], "rt_priority = 120: expected an integer from 0 (normal scheduling) to 99"),
    # a directory where no file can be made: found when the link is made, not before
    (["--link", "/proc/board"], "link = '/proc/board': expected a path where a symbolic link can be made"),
])
def test_command_line_bad_arguments(args, message, capsys):
    assert main(["emulate", "wall", *args]) == 2
    out = capsys.readouterr()
    assert out.out == "" and out.err.startswith("haptics: error: ") and message in out.err and out.err.count("\n") == 1


def test_a_link_that_cannot_be_made_is_one_line_and_leaves_nothing_behind(tmp_path):
    """The link path turns into a directory between the emulator's check of it and its opening
    the port (the user's, never replaced): a refusal naming it, the pseudo-terminal closed, and
    no temporary link left beside it (the old emulator raised IsADirectoryError and left a
    dangling ``board.new``)."""
    emulator = BoardEmulator(scenario("wall").device, rng=np.random.default_rng(0),
                             params=BoardParams(link_path=tmp_path / "board"))
    (tmp_path / "board").mkdir()
    with pytest.raises(ConfigError, match=r"^link = '.*board': expected a path where a symbolic link can be made"):
        emulator.open()
    assert sorted(os.listdir(tmp_path)) == ["board"] and emulator._master == -1
    emulator.close()
    assert (tmp_path / "board").is_dir()


def test_an_emulator_removes_its_link_at_the_end_but_not_one_another_emulator_took_over(tmp_path):
    link = tmp_path / "board"
    first, second = (BoardEmulator(scenario("wall").device, rng=np.random.default_rng(0),
                                   params=BoardParams(link_path=link)) for _ in range(2))
    first.open()
    second.open()
    assert os.readlink(link) == second.port != first.port
    first.close()  # the link is the second's now: left to it
    assert os.readlink(link) == second.port
    second.close()
    assert os.listdir(tmp_path) == []


def test_an_emulator_dies_with_the_process_that_started_it_however_that_dies(tmp_path):
    """A script starts an emulator and is killed (SIGKILL: no time to stop anything). The kernel
    sends the emulator SIGTERM (PR_SET_PDEATHSIG), which it handles as a Ctrl-C: it ends and
    removes its link. (The old emulator ran on, its port and link left behind.)"""
    link = tmp_path / "board"
    script = ("import sys, time\nfrom haptics.link.emulator_process import EmulatorProcess\n"
              f"with EmulatorProcess('wall', link_path={str(link)!r}) as board:\n"
              "    print(board.proc.pid, flush=True)\n    time.sleep(60)\n")
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        emulator = int(parent.stdout.readline())
        assert link.is_symlink()
    finally:
        parent.kill()
        parent.wait()
    deadline = time.monotonic() + 10
    while _alive(emulator) and time.monotonic() < deadline:
        time.sleep(0.05)
    alive = _alive(emulator)
    if alive:
        os.kill(emulator, signal.SIGKILL)
    assert not alive and not link.is_symlink()


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, ended but not yet reaped by its new parent, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False
