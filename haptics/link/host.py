"""A device board over a serial link: the loop's device interface on the link protocol.

:class:`SerialDevice` opens the port (pyserial: USB CDC, or a pseudo-terminal of
``haptics emulate``), handshakes (HELLO, INFO: the board's version and parameters, checked
first for values no board can have, :func:`~haptics.link.protocol.check_info`, then against the
device configuration the loop runs with) and then, per tick:

* :meth:`~SerialDevice.read` takes the board's next STATUS frame. The board's clock paces the
  loop this way (``has_clock``): a loop that does not pace itself on the host clock runs one
  tick per frame. The frame's ADC codes, counts and times become the :class:`~estimation.Sample`
  (counts and times unwrapped from 32 bits, times in seconds of the board's clock);
* :meth:`~SerialDevice.write` sends a COMMAND (current in the board's LSBs, or a voltage as a
  duty of the supply), with ``ENABLE`` and ``KICK``.

Waiting. Each frame is due one period after the arrival of the last one taken; a tick waits
for it until ``timeout_s`` past that, and a tick without a frame moves the due time on by one
period, so a silent board costs one period per tick after the first, never ``timeout_s`` per
tick: a run takes its ticks' time whatever the board does. A host more than ``timeout_s``
behind its due times drops the rest of its lag (no burst of ticks without waiting).

Faults never raise here. Each tick takes the *newest* frame the host has: frames that queued up
behind it (a host that fell behind, a burst after a late frame) are skipped and counted
(``behind``), so the torque is never computed from a position older than the newest one. A tick
gets no fresh sample when no frame came in time (``timeout``) or the frame's clock step is
impossible (``clock step``, below): its sample is the last one, unchanged, which the loop's
safety holds through as a late sample for a few ticks (a transient fault), then refuses as
stale. Other events are recorded with the frame's fresh sample: a frame that is not the one
after the last (``gap``; ``crc error`` when frames were lost to CRC errors since), the board
reporting its watchdog tripped or the command refused. The first frame after a restart is
taken as it is.

The board's clock. The step of the board's 32-bit microsecond clock from one frame to the next
is its forward difference modulo 2^32 (so the counter's wrap is a step of one period like any
other). It must be at least 1 us (a clock that stands still or goes back is no clock) and at
most the host's time between the two frames' arrivals plus ``clock_slack_s`` (the board's clock
cannot run ahead of the host's: a clock gone back reads as a step of up to 4295 s). A frame
whose step is outside is refused (``clock step``); the next frame's step is taken from it, so a
board whose clock was set back once costs one frame and a clock that keeps going back is
refused on every frame.

A lost board. When the port fails (a read or write error, a pulled cable, a write that does not
complete within ``write_timeout_s``) or no valid frame has come for ``lost_after_s``, the link
is down (``disconnected``, counted in ``disconnects``): the last sample is kept with
``STATUS_DEVICE_LOST`` set, a dangerous fault, zero torque at once. While it is down the ticks
are held to the nominal period on the host clock and the host, never waiting for it, reopens a
failed port every ``reconnect_interval_s`` and sends HELLO every ``reconnect_interval_s``
(without a restart, and only when the port can take it at once), so the loop goes on where the
board answers (a pseudo-terminal's stable link path, a USB device's name). An answer whose INFO
is impossible or not the configured device's is not taken: the link stays down. A reconnection
is a new handshake: it is counted (``reconnects``) and the sequence numbers are taken afresh
from its first frame, so a board that restarted meanwhile (its sequence from 0 again) is not
counted as frames lost; ``frames_lost`` counts the frames missing within a connection.

Every event, the counters and the latency are in :attr:`SerialDevice.link`
(:class:`~haptics.link.stats.LinkStats`).
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import time
from collections import deque
from dataclasses import dataclass

import serial

from estimation import STATUS_CURRENT_SATURATED, STATUS_DEVICE_LOST, STATUS_VOLTAGE_SATURATED, Sample, checks
from estimation.errors import ConfigError
from haptics.device.config import DeviceConfig
from haptics.device.driver import DriveMode
from haptics.link import protocol as p
from haptics.link.stats import LinkEvent, LinkStats

__all__ = ["LinkParams", "SerialDevice"]

_SENT_RING = 1024  # commands whose send time is kept, for the latency


@dataclass(frozen=True, kw_only=True)
class LinkParams:
    """How the host runs the link.

    Attributes
    ----------
    timeout_s : float
        Longest wait for a frame past its due time (a period after the last frame's arrival)
        before the tick is a ``timeout``, s (> 0).
    write_timeout_s : float
        Longest a frame may wait to be taken by the port, s (> 0): a board that has stopped
        reading fills the port's buffer, and a write that does not complete in this time is a
        lost port (``disconnected``), so no write blocks the loop. Default 10 ms: a COMMAND frame
        takes 0.2 ms on the wire at 921600 baud.
    handshake_timeout_s : float
        Longest wait for INFO at connect, s (> 0).
    reconnect_interval_s : float
        Time between two attempts to reopen a lost port or to repeat HELLO, s (> 0).
    lost_after_s : float
        Time without a valid frame after which the board is lost (``disconnected``), and the
        longest wait for the board's answer to the restart at the start of a run, s (> 0).
        Default 0.25 s: five times a board's 50 ms watchdog, and more than ten times the longest
        stall of a working link on a loaded machine (some 20 ms).
    clock_slack_s : float
        How far the board's clock may step beyond the host's time between two frames' arrivals,
        s (> 0; see the module docstring). Default 1 s: far more than a frame's delay on a loaded
        host (tens of ms), far less than the 4295 s that a clock gone back reads as.
    baudrate : int
        Line rate (ignored by USB CDC and pseudo-terminals).
    """

    timeout_s: float = 0.003
    write_timeout_s: float = 0.01
    handshake_timeout_s: float = 1.0
    reconnect_interval_s: float = 0.1
    lost_after_s: float = 0.25
    clock_slack_s: float = 1.0
    baudrate: int = 921600

    def __post_init__(self) -> None:
        checks.positive("timeout_s", self.timeout_s)
        checks.positive("write_timeout_s", self.write_timeout_s)
        checks.positive("handshake_timeout_s", self.handshake_timeout_s)
        checks.positive("reconnect_interval_s", self.reconnect_interval_s)
        checks.positive("lost_after_s", self.lost_after_s)
        checks.positive("clock_slack_s", self.clock_slack_s)
        checks.integer_at_least("baudrate", self.baudrate, 1)


def _check_board(info: p.BoardInfo, config: DeviceConfig, port: str) -> None:
    """Raise :class:`ConfigError` where the board's INFO is impossible (naming the INFO field) or
    the board is not the configured device (naming the configuration's field)."""
    if info.version != p.PROTOCOL_VERSION:
        raise ConfigError("device", port, f"a board speaking protocol version {p.PROTOCOL_VERSION} "
                                          f"(it speaks {info.version})")
    p.check_info(info)
    tick_us = config.simulation.tick_s * 1e6
    if abs(info.period_us - tick_us) > 1e-6 * tick_us:
        raise ConfigError("simulation.tick_s", config.simulation.tick_s,
                          f"the board's frame period, {info.period_us} us")
    for counts in info.counts_per_rev:
        if counts != config.encoder.counts_per_rev:
            raise ConfigError("encoder.counts_per_rev", config.encoder.counts_per_rev, f"the board's {counts}")
    drive = p.DRIVE_CURRENT if config.driver.mode is DriveMode.CURRENT else p.DRIVE_DUTY
    if info.drive != drive:
        board = DriveMode.CURRENT if info.drive == p.DRIVE_CURRENT else DriveMode.VOLTAGE
        raise ConfigError("driver.mode", config.driver.mode.value, f"the board's drive, {board}")
    for name, board_value, value in (("current_limit_A", info.current_limit_A, config.driver.current_limit_A),
                                     ("supply_V", info.supply_V, config.driver.supply_V)):
        # the board sends float32: equal to 1e-6 relative
        if not math.isclose(board_value, value, rel_tol=1e-6):
            raise ConfigError(f"driver.{name}", value, f"the board's {board_value:g}")


def _sleep_until(t_ns: int) -> None:
    while (left := t_ns - time.perf_counter_ns()) > 0:
        time.sleep(left * 1e-9)


class SerialDevice:
    """The board on ``port`` as the loop's device (see the module docstring).

    Parameters
    ----------
    port : str
        Serial port name (``/dev/ttyACM0``, a pseudo-terminal, or an emulator's link path).
    config : DeviceConfig
        The device the loop believes it runs; the board must match its tick, encoder, drive mode,
        current limit and supply.
    params : LinkParams, optional
        Timeouts and reconnection.

    Raises
    ------
    ConfigError
        If the port cannot be opened, the board does not answer the handshake, its INFO says
        what no board can (naming the INFO field), or it is not the configured device.
    """

    #: The board's frames pace the loop.
    has_clock = True

    def __init__(self, port: str, config: DeviceConfig, params: LinkParams | None = None) -> None:
        self.port = port
        self.config = config
        self.params = params or LinkParams()
        self.dt_s = config.simulation.tick_s
        self._period_ns = round(self.dt_s * 1e9)
        self._timeout_ns = round(self.params.timeout_s * 1e9)
        self._write_timeout_ns = round(self.params.write_timeout_s * 1e9)
        self._lost_after_ns = round(self.params.lost_after_s * 1e9)
        self._slack_us = round(self.params.clock_slack_s * 1e6)
        self.link = LinkStats(lost_after_ticks=math.ceil(self.params.lost_after_s / self.dt_s))
        self._parser = p.FrameParser()
        # each frame with its arrival and the CRC errors the parser had met up to it
        self._queue: deque[tuple[p.Frame, int, int]] = deque()
        self._ser: serial.Serial | None = None
        self._connected = False
        self._restart_pending = False
        self._last_attempt_ns = -(10**18)
        self._hello_ns = 0
        self._due_ns = 0  # when the next frame is due
        self._valid_ns = 0  # when the last valid frame came (or the link came up)
        self._cmd_seq = 0
        self._sent_ns = [0] * _SENT_RING
        self._sent_seq = [-1] * _SENT_RING
        self._last_ack = -1
        self._ack_known = False
        self._seq = -1
        self._t_us = self._raw_t = 0
        self._arrived_ns = 0  # when the frame of _raw_t came
        self._fresh_clock = True
        self._raw_counts: list[int] = []
        self._counts: list[int] = []
        self._crc_seen = 0
        self.n_joints = 0
        try:
            self._ser = self._open(port)
        except (serial.SerialException, OSError, ValueError) as error:
            raise ConfigError("device", f"serial:{port}", f"a serial port that opens ({error})") from None
        payload = self._handshake(False, self.params.handshake_timeout_s)
        if payload is None:
            self.close()
            raise ConfigError("device", f"serial:{port}",
                              f"a board answering HELLO within {self.params.handshake_timeout_s} s")
        try:
            info = p.decode_info(payload)
            _check_board(info, config, port)
        except ConfigError:
            self.close()
            raise
        self.info = info
        self.n_joints = info.axes
        self.samples = tuple(Sample() for _ in range(info.axes))
        self._raw_counts = [0] * info.axes
        self._counts = [0] * info.axes
        self._modes = [p.MODE_CURRENT if info.drive == p.DRIVE_CURRENT else p.MODE_DUTY] * info.axes
        self._values = [0] * info.axes
        self._command = p.CommandFrame(info.axes)  # the tick's COMMAND, built in place
        self._per_unit = 1.0 / info.current_lsb_A if info.drive == p.DRIVE_CURRENT else p.DUTY_FULL / info.supply_V
        self._connected_to(False)

    # -- connection ---------------------------------------------------------------------------

    def close(self) -> None:
        """Close the port."""
        if self._ser is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                self._ser.close()
        self._ser = None
        self._connected = False

    def _open(self, port: str) -> serial.Serial:
        """The port, non-blocking (reads do not wait; writes are :meth:`_send_frame`'s)."""
        return serial.Serial(port, self.params.baudrate, timeout=0)

    def _lost(self) -> None:
        """The port failed: closed, the link down."""
        self.close()
        self.link.disconnects += 1

    def _send(self, kind: int, seq: int, payload: bytes) -> None:
        self._send_frame(p.encode_frame(kind, seq, payload))

    def _send_frame(self, frame: bytes | bytearray) -> None:
        """Write ``frame``; if the port does not take all of it at once, wait for it to take the
        rest for at most ``write_timeout_s``, else the port is lost. (The port is non-blocking.
        pyserial's own write would also fail a write that completed but was preempted past its
        timeout, as a loaded machine does: a false disconnection.)"""
        try:
            fd = self._ser.fileno()
            left = memoryview(frame)
            deadline = 0
            while True:
                with contextlib.suppress(BlockingIOError):
                    left = left[os.write(fd, left):]
                if not left:
                    return
                now = time.perf_counter_ns()
                deadline = deadline or now + self._write_timeout_ns
                if now >= deadline or not select.select([], [fd], [], (deadline - now) * 1e-9)[1]:
                    break
        except (serial.SerialException, OSError, ValueError):
            pass
        self._lost()

    def _hello(self, restart: bool) -> None:
        """HELLO, if the port takes it at once (a board that stopped reading fills the port: then
        the next attempt tries again)."""
        self._parser.reset()
        self._queue.clear()
        self._hello_ns = time.perf_counter_ns()
        try:
            _, writable, _ = select.select([], [self._ser.fileno()], [], 0)
        except (OSError, ValueError):
            self._lost()
            return
        if writable:
            self._send(p.MessageType.HELLO, self._cmd_seq,
                       p.HELLO.pack(p.PROTOCOL_VERSION, p.RESTART if restart else 0))

    def _handshake(self, restart: bool, timeout_s: float) -> bytes | None:
        """HELLO, then wait up to ``timeout_s`` for INFO (repeating HELLO); INFO's payload, or ``None``."""
        deadline = time.perf_counter_ns() + round(timeout_s * 1e9)
        interval = round(self.params.reconnect_interval_s * 1e9)
        try:
            self._ser.reset_input_buffer()
        except (serial.SerialException, OSError):
            self._lost()
            return None
        self._hello(restart)
        while self._ser is not None and (now := time.perf_counter_ns()) < deadline:
            if now - self._hello_ns > interval:
                self._hello(restart)
                continue
            item = self._next(p.MessageType.INFO, min(deadline, self._hello_ns + interval))
            if item is not None:
                return item[0].payload
        return None

    def _rejoined(self, payload: bytes) -> bool:
        """Whether INFO's ``payload`` is the board this device was connected to (its INFO valid,
        the configured device, as many axes)."""
        try:
            info = p.decode_info(payload)
            _check_board(info, self.config, self.port)
        except ConfigError:
            return False  # another board on the port, or a broken one: stay down
        return info.axes == self.n_joints

    def _connected_to(self, restart: bool) -> None:
        """The link is up after a handshake: the sequence numbers are taken afresh."""
        self._connected = True
        self._valid_ns = time.perf_counter_ns()
        self._ack_known = False  # the first frame's acknowledgement may be of a command sent before
        self._seq = -1  # the first frame is the first of this connection
        if restart:
            self._restart_pending = False
            self._fresh_clock = True  # the board's clock and counts restart: take them as they are

    def _reconnect(self) -> None:
        """While the link is down: reopen a failed port, repeat HELLO, take INFO; never waits, never raises."""
        now = time.perf_counter_ns()
        interval = round(self.params.reconnect_interval_s * 1e9)
        if self._ser is None:
            if now - self._last_attempt_ns < interval:
                return
            self._last_attempt_ns = now
            try:
                self._ser = self._open(self.port)
                self._ser.reset_input_buffer()
            except (serial.SerialException, OSError, ValueError):
                self._ser = None
                return
            self._hello(self._restart_pending)
            return
        if now - self._hello_ns > interval:
            self._hello(self._restart_pending)
            if self._ser is None:
                return
        item = self._next(p.MessageType.INFO, now)
        if item is None or not self._rejoined(item[0].payload):
            return
        self.link.reconnects += 1
        self._connected_to(self._restart_pending)

    # -- bytes in -----------------------------------------------------------------------------

    def _pump(self, until_ns: int) -> bool:
        """Read what has come (waiting until ``until_ns`` for something) into the frame queue;
        ``False`` if nothing came in time or the port failed."""
        ser = self._ser
        if ser is None:
            return False
        try:
            remaining = (until_ns - time.perf_counter_ns()) * 1e-9
            if not ser.in_waiting:
                ready, _, _ = select.select([ser.fileno()], [], [], max(0.0, remaining))
                if not ready:
                    return False
            data = ser.read(max(1, ser.in_waiting))
        except (serial.SerialException, OSError):
            self._lost()
            return False
        arrived = time.perf_counter_ns()
        self.link.bytes += len(data)
        parser = self._parser
        parser.feed(data)
        queue = self._queue
        while (frame := parser.next_frame()) is not None:
            queue.append((frame, arrived, parser.crc_errors))
        self.link.crc_errors = parser.crc_errors
        self.link.discarded_bytes = parser.discarded_bytes
        return True

    def _next(self, kind: int, until_ns: int) -> tuple[p.Frame, int, int] | None:
        """The next frame of ``kind``, its arrival and the CRC errors met up to it (frames of other
        kinds are dropped), waiting for it until ``until_ns``; a deadline already past still takes
        what has come, and bytes that keep coming (a board sending garbage) never hold it past the
        deadline."""
        queue = self._queue
        polled = False
        while True:
            while queue:
                item = queue.popleft()
                if item[0].kind == kind:
                    return item
            if polled and time.perf_counter_ns() >= until_ns:
                return None
            polled = True
            if not self._pump(until_ns):
                return None

    # -- the device interface -----------------------------------------------------------------

    def reset(self) -> None:
        """Stop the motors and handshake with ``RESTART`` (the board's clock and counts restart at
        zero; an emulator restarts its plant too), waiting up to ``lost_after_s`` for the answer.
        If the board does not answer, the run starts with the link down and the restart happens
        at the reconnection. Never raises."""
        self._restart_pending = True
        for s in self.samples:
            s.t_s, s.counts, s.current_A, s.voltage_V, s.status, s.edge_t_s = 0.0, 0, 0.0, 0.0, 0, -math.inf
        self._connected = False
        if self._ser is None:
            self._reconnect()
        else:
            payload = self._handshake(True, self.params.lost_after_s)
            if payload is not None and self._rejoined(payload):
                self._connected_to(True)
        self._due_ns = time.perf_counter_ns() + self._period_ns

    def stop(self) -> None:
        """Motors off (a COMMAND without ``ENABLE``); the port stays open."""
        if self._connected and self._ser is not None:
            self._send(p.MessageType.COMMAND, self._cmd_seq, p.encode_command(
                p.KICK, [p.MODE_OFF] * self.n_joints, [0] * self.n_joints))
            self._cmd_seq = (self._cmd_seq + 1) & 0xFFFF

    def read(self) -> tuple[Sample, ...]:
        """The board's next frame as samples, or the last samples unchanged (see the module docstring)."""
        link = self.link
        now = time.perf_counter_ns()
        # the frame due now; a host more than timeout_s behind its due times drops the rest of its lag
        due = max(self._due_ns, now - self._timeout_ns)
        self._due_ns = due + self._period_ns
        if not self._connected:
            self._reconnect()
            _sleep_until(due)  # the tick held to the nominal period: there are no frames to wait on
            return self._lost_sample()
        item = self._next(p.MessageType.STATUS, due + self._timeout_ns)
        if item is None:
            if not self._connected:
                return self._lost_sample()
            link.timeouts += 1
            return self._no_frame(LinkEvent.TIMEOUT, 0)
        frame, arrived, crc_errors = item
        queue = self._queue
        event = LinkEvent.NONE
        # the newest frame that has come (read without waiting); the others are skipped
        self._pump(now)
        skipped = 0
        while queue:
            newer = queue.popleft()
            if newer[0].kind == p.MessageType.STATUS:
                skipped += 1
                frame, arrived, crc_errors = newer
        backlog = skipped  # the frames that were waiting behind the one the tick would have taken
        if skipped:
            link.frames_skipped += skipped
            event = LinkEvent.BEHIND
        if len(frame.payload) != p.status_length(self.n_joints):  # another board's frame: not ours
            return self._no_frame(LinkEvent.GAP, backlog)
        t_raw, ack, flags = p.STATUS_HEAD.unpack_from(frame.payload)
        if not self._fresh_clock:
            step_us = (t_raw - self._raw_t) & 0xFFFFFFFF
            if not 0 < step_us <= (arrived - self._arrived_ns) // 1000 + self._slack_us:
                # an impossible step: the frame is refused, the next step is taken from it
                self._raw_t, self._arrived_ns, self._seq = t_raw, arrived, frame.seq
                link.clock_steps += 1
                return self._no_frame(LinkEvent.CLOCK_STEP, backlog)
        link.frames += 1
        self._valid_ns = self._arrived_ns = arrived
        self._due_ns = arrived + self._period_ns
        latency = math.nan
        if not self._ack_known:
            self._ack_known = True
            self._last_ack = ack
        elif ack != self._last_ack:
            self._last_ack = ack
            slot = ack % _SENT_RING
            if self._sent_seq[slot] == ack:
                latency = (arrived - self._sent_ns[slot]) * 1e-3
        seq = frame.seq
        expected = (self._seq + 1) & 0xFFFF
        # the sequence numbers jump over the frames skipped (received) and any lost on the wire; a
        # loss outranks the skip as the tick's event
        lost = ((seq - expected) & 0xFFFF) - skipped if self._seq >= 0 else 0
        if lost > 0:
            link.gaps += 1
            link.frames_lost += lost
            # lost to CRC errors: the parser met one between the last frame taken and this one
            event = LinkEvent.CRC_ERROR if crc_errors > self._crc_seen else LinkEvent.GAP
        self._crc_seen = crc_errors
        self._seq = seq
        if flags & p.WATCHDOG:
            link.watchdog += 1
            event = event or LinkEvent.WATCHDOG
        if flags & p.BAD_COMMAND:
            link.bad_command += 1
            event = event or LinkEvent.BAD_COMMAND
        self._take(frame.payload, t_raw)
        self._fill(frame.payload)
        link.record(event, latency, backlog)
        return self.samples

    def _no_frame(self, event: LinkEvent, backlog: int) -> tuple[Sample, ...]:
        """A tick without a valid frame: the last samples unchanged, or, ``lost_after_s`` after
        the last valid frame, the board lost."""
        if time.perf_counter_ns() - self._valid_ns > self._lost_after_ns:
            self._connected = False
            self.link.disconnects += 1
            return self._lost_sample()
        self.link.record(event, math.nan, backlog)
        return self.samples

    def _lost_sample(self) -> tuple[Sample, ...]:
        """A tick with the board lost: the last samples, marked ``STATUS_DEVICE_LOST``."""
        self.link.record(LinkEvent.DISCONNECTED, math.nan, 0)
        for s in self.samples:
            s.status |= STATUS_DEVICE_LOST
        return self.samples

    def _take(self, payload: bytes, t_raw: int) -> None:
        """Follow the board's clock and counts (unwrapped from 32 bits) through every frame."""
        offset, size = p.STATUS_HEAD.size, p.STATUS_AXIS.size
        fresh = self._fresh_clock
        self._fresh_clock = False
        self._t_us = t_raw if fresh else self._t_us + ((t_raw - self._raw_t) & 0xFFFFFFFF)
        self._raw_t = t_raw
        for j in range(self.n_joints):
            raw = p.STATUS_AXIS.unpack_from(payload, offset + j * size)[0]
            self._counts[j] = raw if fresh else self._counts[j] + p.wrap_int32(raw - self._raw_counts[j])
            self._raw_counts[j] = raw

    def _fill(self, payload: bytes) -> None:
        info = self.info
        t_us, raw_t = self._t_us, self._raw_t
        offset, size = p.STATUS_HEAD.size, p.STATUS_AXIS.size
        for j, s in enumerate(self.samples):
            _, current, voltage, edge_raw, axis_flags = p.STATUS_AXIS.unpack_from(payload, offset + j * size)
            s.t_s = t_us * 1e-6
            s.counts = self._counts[j]
            s.current_A = info.current_offset_A[j] + info.current_scale_A[j] * current
            s.voltage_V = info.voltage_offset_V[j] + info.voltage_scale_V[j] * voltage
            s.status = (STATUS_CURRENT_SATURATED if axis_flags & p.CURRENT_RAIL else 0) | (
                STATUS_VOLTAGE_SATURATED if axis_flags & p.VOLTAGE_RAIL else 0)
            # the edge is before the frame's time: its age modulo 2^32
            s.edge_t_s = (t_us - ((raw_t - edge_raw) & 0xFFFFFFFF)) * 1e-6 if axis_flags & p.EDGE_VALID else -math.inf

    def write(self, commands: list[float]) -> None:
        """Send the commands (A in current drive, V in voltage drive), enabled, kicking the watchdog."""
        if not self._connected:
            return
        values, per_unit = self._values, self._per_unit
        for j in range(self.n_joints):
            u = commands[j] * per_unit
            # a non-finite command is sent as zero; the rest rounds to the LSB within the int16 range
            if not math.isfinite(u):
                u = 0.0
            v = round(u)
            values[j] = p.DUTY_FULL if v > p.DUTY_FULL else (-p.DUTY_FULL if v < -p.DUTY_FULL else v)
        seq = self._cmd_seq
        slot = seq % _SENT_RING
        self._sent_seq[slot] = seq
        self._sent_ns[slot] = time.perf_counter_ns()
        self._send_frame(self._command.fill(seq, p.ENABLE | p.KICK, self._modes, values))
        self._cmd_seq = (seq + 1) & 0xFFFF
