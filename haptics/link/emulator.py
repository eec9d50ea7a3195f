"""A board emulator on a pseudo-terminal: the simulated plant and sensors behind the link protocol.

:class:`BoardEmulator` does what a device board's firmware does, in a process of its own:
every tick of its own clock (``time.perf_counter_ns``, missed periods skipped, not caught up),

1. it applies the latest command received before the tick (zero-order hold over the tick: a
   command computed from tick k's frame acts from tick k + 1), or none if the watchdog tripped;
2. it steps the plant one tick (a :class:`~haptics.device.simulated.SimulatedDevice`: MuJoCo, driver, hand,
   encoder, current sensor (a Hall sensor or a shunt amplifier, as configured), voltage divider, ADCs);
3. it sends the tick's STATUS frame: the sensors' readings as the ADC codes and counts a board
   would read (see :mod:`haptics.link.protocol`).

Between ticks it answers HELLO (with INFO), PING (with PONG) and takes COMMAND frames. The
watchdog counts the board's ticks: the first tick that begins more than ``watchdog_s`` after the
tick in which the last valid COMMAND with ``KICK`` arrived runs with the motors off (so they stop
between ``watchdog_s`` and one tick more after the kick), and every STATUS frame from the one
sampled at its end raises the ``WATCHDOG`` flag, until the next kick. The board starts
disabled (motors off, the watchdog not armed) and streams STATUS frames from the start.

Emulator only (no board can do it): HELLO with ``RESTART`` also restarts the plant at rest and
the scripted hand at its time zero, so a run over the link sees its scenario from the start, as
the simulated device's reset gives it.

ADC readings. The sensor models average ``oversampling`` conversions of ``adc_bits`` each; the
board sends their sum, so a reading is ``offset + scale * code`` with ``scale = lsb / n`` (the
link's codes are 16-bit: ``n (2^bits - 1) <= 65535``). Times are the plant's, ``tick * tick_s``,
in microseconds: the board's clock is its tick.

Injected link faults (:class:`Injected`, on a tick number counted from the host's last restart;
none before the first, so a host can connect first):
``corrupt`` flips a byte of that tick's frame (a CRC error at the host), ``drop`` does not send
it, ``stall`` sends nothing and reads nothing for ``duration_s`` (the plant and the watchdog go
on), ``unplug`` closes the pseudo-terminal for ``duration_s`` and then opens a new one (a pulled
and replugged cable); the stable path ``link_path`` (a symbolic link to the current
pseudo-terminal) is what a host reconnects to.
"""

from __future__ import annotations

import contextlib
import enum
import math
import os
import select
import struct
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from estimation import STATUS_CURRENT_SATURATED, STATUS_VOLTAGE_SATURATED, checks
from estimation.errors import ConfigError
from haptics.device.config import DeviceConfig
from haptics.device.driver import DriveMode
from haptics.device.hand import Intent
from haptics.device.sensors import AnalogSensorParams
from haptics.link import protocol as p

__all__ = ["BoardEmulator", "BoardParams", "Injected", "LinkInjection", "parse_injections"]


class LinkInjection(enum.StrEnum):
    """A link fault the emulator can inject (see the module docstring); each member is the KIND
    word of ``--inject``."""

    CORRUPT = "corrupt"
    DROP = "drop"
    STALL = "stall"
    UNPLUG = "unplug"


@dataclass(frozen=True, kw_only=True)
class Injected:
    """``kind`` on board tick ``tick`` (since the host's last restart), lasting ``duration_s`` (stall, unplug).

    Attributes
    ----------
    kind : LinkInjection
        The fault; the word is accepted and stored as the member.
    tick : int
        Board tick on which it fires (>= 0).
    duration_s : float
        How long a stall or an unplug lasts, s (>= 0).
    """

    kind: LinkInjection
    tick: int
    duration_s: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in tuple(LinkInjection):
            raise ConfigError("kind", self.kind, f"one of {', '.join(LinkInjection)}")
        object.__setattr__(self, "kind", LinkInjection(self.kind))
        checks.integer_at_least("tick", self.tick, 0)
        checks.non_negative("duration_s", self.duration_s)


def parse_injections(text: str) -> tuple[Injected, ...]:
    """``KIND@TICK[:SECONDS],...`` (e.g. ``corrupt@500,drop@800,unplug@1500:0.2``) as injections.

    Raises
    ------
    ConfigError
        On an unknown kind, a tick that is not a non-negative integer or a bad duration.
    """
    out = []
    for item in (x for x in text.split(",") if x):
        kind, _, rest = item.partition("@")
        tick_text, _, seconds = rest.partition(":")
        if kind not in tuple(LinkInjection):
            raise ConfigError("inject", item, f"KIND@TICK[:SECONDS] with KIND one of {', '.join(LinkInjection)}")
        try:
            tick = int(tick_text)
            duration = float(seconds) if seconds else 0.0
        except ValueError:
            raise ConfigError("inject", item, "KIND@TICK[:SECONDS]: an integer tick, a duration in seconds") from None
        if not math.isfinite(duration):
            raise ConfigError("inject", item, "a finite duration in seconds")
        out.append(Injected(kind=kind, tick=tick, duration_s=duration))
    return tuple(out)


@dataclass(frozen=True, kw_only=True)
class BoardParams:
    """The emulated board.

    Attributes
    ----------
    axes : int
        Motor axes (1 or 2), each a copy of the device.
    watchdog_s : float
        Time without a kicking command after which the motors turn off, s (> 0, whole milliseconds).
    link_path : Path or None
        A symbolic link kept pointing at the current pseudo-terminal (``None``: none).
    injections : tuple of Injected
        Link faults to inject.
    """

    axes: int = 1
    watchdog_s: float = 0.05
    link_path: Path | None = None
    injections: tuple[Injected, ...] = ()

    def __post_init__(self) -> None:
        if self.axes not in (1, 2):
            raise ConfigError("axes", self.axes, "1 or 2")
        checks.positive("watchdog_s", self.watchdog_s)
        ms = self.watchdog_s * 1e3
        if abs(ms - round(ms)) > 1e-9 * ms or not 1 <= round(ms) <= 0xFFFF:
            raise ConfigError("watchdog_s", self.watchdog_s, "whole milliseconds from 0.001 to 65.535 s")
        if self.link_path is not None:
            object.__setattr__(self, "link_path", Path(self.link_path))
            try:
                if not self.link_path.parent.is_dir():
                    raise ConfigError("link", str(self.link_path), "a path in an existing directory")
                if self.link_path.exists() and not self.link_path.is_symlink():
                    # a file, a directory: the user's, never replaced nor removed
                    raise ConfigError("link", str(self.link_path), "a free path or a symbolic link (this is an "
                                      "existing file or directory, which the emulator would replace)")
            except OSError as error:  # a name too long for the file system, a loop of links
                raise ConfigError("link", str(self.link_path), f"a path the file system takes ({error.strerror})"
                                  ) from None


def _adc(name: str, sensor: AnalogSensorParams) -> tuple[float, float, float]:
    """(scale per code, offset at code 0, code of zero) of a channel whose codes are summed."""
    n = sensor.oversampling
    if not 1 <= sensor.adc_bits <= 16 or n * (2**sensor.adc_bits - 1) > 0xFFFF:
        raise ConfigError(f"{name}.adc_bits", sensor.adc_bits,
                          f"1 to 16 bits with oversampling * (2^bits - 1) <= 65535 (oversampling {n}): "
                          "the link's ADC readings are 16-bit")
    lsb_V = (sensor.adc_high_V - sensor.adc_low_V) / 2**sensor.adc_bits
    gain = sensor.sensitivity_V_per_unit
    # x = (low + lsb (code / n) - zero) / gain = offset + scale code
    scale = _f32(lsb_V / (n * gain))
    offset = _f32((sensor.adc_low_V - sensor.zero_V) / gain)
    return scale, offset, -offset / scale


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _code(x: float, scale: float, zero: float) -> int:
    code = round(zero + x / scale)
    return 0 if code < 0 else (code if code < 0xFFFF else 0xFFFF)


class BoardEmulator:
    """The board of ``config`` (module docstring); :meth:`open` the port, then :meth:`serve`.

    Parameters
    ----------
    config : DeviceConfig
        The device on each axis.
    rng : Generator
        The sensors' noise.
    intent : Intent, optional
        The scripted hand's intent (every axis), if the device has a hand.
    params : BoardParams, optional
        Axes, watchdog, link path, injections.
    """

    def __init__(self, config: DeviceConfig, *, rng: np.random.Generator, intent: Intent | None = None,
                 params: BoardParams | None = None) -> None:
        from haptics.device.simulated import SimulatedDevice

        self.params = params or BoardParams()
        self.config = config
        period_us = config.simulation.tick_s * 1e6
        if abs(period_us - round(period_us)) > 1e-6 * period_us or not 1 <= round(period_us) <= 0xFFFF:
            raise ConfigError("simulation.tick_s", config.simulation.tick_s,
                              "whole microseconds up to 65.535 ms (the link's frame period)")
        self._period_us = round(period_us)
        self._current = _adc("current_sensor", config.current_sensor)
        self._voltage = _adc("voltage_sensor", config.voltage_sensor)
        drv = config.driver
        self._drive = p.DRIVE_CURRENT if drv.mode is DriveMode.CURRENT else p.DRIVE_DUTY
        self._current_lsb = _f32(drv.current_limit_A / p.DUTY_FULL)
        self._supply = drv.supply_V
        axes = self.params.axes
        self.info = p.BoardInfo(
            version=p.PROTOCOL_VERSION, axes=axes, period_us=self._period_us,
            watchdog_ms=round(self.params.watchdog_s * 1e3), drive=self._drive, supply_V=_f32(drv.supply_V),
            current_limit_A=_f32(drv.current_limit_A), current_lsb_A=self._current_lsb,
            counts_per_rev=(config.encoder.counts_per_rev,) * axes,
            current_scale_A=(self._current[0],) * axes, current_offset_A=(self._current[1],) * axes,
            voltage_scale_V=(self._voltage[0],) * axes, voltage_offset_V=(self._voltage[1],) * axes)
        self.device = SimulatedDevice(config, rng=rng, joints=axes, intent=intent)
        self._watchdog_ticks = round(self.params.watchdog_s / config.simulation.tick_s)
        self._parser = p.FrameParser()
        self._replies = bytearray()  # answers to received frames, not sent yet
        self._master = self._slave = -1
        self.port = ""
        self._command = [0.0] * axes
        self._off = [0.0] * axes
        self._restart()
        self._armed = False  # injections wait for a host's first restart
        #: Counters, for the summary at the end.
        self.frames_sent = 0
        self.commands = 0
        self.watchdog_trips = 0
        self.bad_commands = 0
        self.overruns = 0
        self.skipped_periods = 0
        self.unsent = 0

    # -- the port -----------------------------------------------------------------------------

    def open(self) -> str:
        """Open a pseudo-terminal (raw); returns the name of the port a host opens.

        The link path is replaced in one step (a symbolic link made beside it under a name of
        this process's, then renamed over it), so a host never finds it missing or half made.

        Raises
        ------
        ConfigError
            If the link cannot be made there (the pseudo-terminal is closed again, and nothing
            is left behind).
        """
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        tty.setraw(self._master)
        os.set_blocking(self._master, False)
        self.port = os.ttyname(self._slave)
        link = self.params.link_path
        if link is not None:
            temporary = link.with_name(f".{link.name}.{os.getpid()}.new")
            try:
                temporary.unlink(missing_ok=True)
                temporary.symlink_to(self.port)
                os.replace(temporary, link)
            except OSError as error:
                with contextlib.suppress(OSError):
                    temporary.unlink(missing_ok=True)
                self.close()
                raise ConfigError("link", str(link), f"a path where a symbolic link can be made ({error.strerror})"
                                  ) from None
        self._parser.reset()
        return str(link) if link is not None else self.port

    def close(self) -> None:
        """Close the pseudo-terminal, and remove the link path if it is still this board's (a link
        that another emulator has since taken over is left to it)."""
        port = self.port if self._slave >= 0 else ""
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = -1
        link = self.params.link_path
        if link is not None and port:
            with contextlib.suppress(OSError):
                if os.readlink(link) == port:
                    link.unlink()

    # -- the board's state --------------------------------------------------------------------

    def _restart(self) -> None:
        self.device.reset()
        self._fired: set[int] = set()
        self._silent_until = -1  # tick until which nothing is sent or read (a stall)
        self._plugged_at = -1  # tick at which an unplugged cable comes back
        self._restart_board()

    def _restart_board(self) -> None:
        """The board logic's state after a restart (motors off, the watchdog not armed)."""
        self._fresh = True  # the next tick sends the sample at tick 0
        self._kicked_tick = -1  # no kick yet: motors off, watchdog not armed
        self._tripped = False
        self._enabled = False
        self._bad = False
        self._ack = 0
        for j in range(len(self._command)):
            self._command[j] = 0.0

    @property
    def tick(self) -> int:
        """The board's tick number since its last restart."""
        return self.device.tick

    def _write(self, frame: bytes, corrupt: bool = False) -> None:
        if corrupt:
            frame = bytearray(frame)
            frame[p.HEADER.size] ^= 0xFF
            frame = bytes(frame)
        try:
            os.write(self._master, frame)
            self.frames_sent += 1
        except OSError:  # nobody reads the other end and its buffer is full: the frame is lost
            self.unsent += 1

    def _send(self, kind: int, seq: int, payload: bytes) -> None:
        self._replies += p.encode_frame(kind, seq, payload)

    # -- the board logic: what the firmware does (FirmwareEmulator runs the C core instead) ----

    def _take_bytes(self, data: bytes) -> None:
        """Parse received bytes, take their frames and queue the answers in ``_replies``."""
        parser = self._parser
        parser.feed(data)
        while (frame := parser.next_frame()) is not None:
            self._handle(frame)

    def _handle(self, frame: p.Frame) -> None:
        kind = frame.kind
        if kind == p.MessageType.HELLO:
            _version, flags = p.HELLO.unpack(frame.payload)
            if flags & p.RESTART:
                self._restart()
                self._armed = True
            self._send(p.MessageType.INFO, self.tick, p.encode_info(self.info))
        elif kind == p.MessageType.PING:
            self._send(p.MessageType.PONG, self.tick, frame.payload)
        elif kind == p.MessageType.COMMAND:
            self._take_command(frame)

    def _take_command(self, frame: p.Frame) -> None:
        axes = self.params.axes
        if len(frame.payload) != p.COMMAND_HEAD.size + axes * p.COMMAND_AXIS.size:
            self._bad = True
            self.bad_commands += 1
            return
        self.commands += 1
        (flags,) = p.COMMAND_HEAD.unpack_from(frame.payload)
        self._ack = frame.seq
        self._enabled = bool(flags & p.ENABLE)
        if flags & p.KICK:
            self._kicked_tick = self.tick
            self._tripped = False
        bad = False
        for j in range(axes):
            mode, value = p.COMMAND_AXIS.unpack_from(frame.payload, p.COMMAND_HEAD.size + j * p.COMMAND_AXIS.size)
            if mode == p.MODE_OFF or not self._enabled:
                self._command[j] = 0.0
            elif mode == self._drive == p.MODE_CURRENT:
                self._command[j] = value * self._current_lsb
            elif mode == self._drive == p.MODE_DUTY:
                self._command[j] = value / p.DUTY_FULL * self._supply
            else:
                bad = True
                self._command[j] = 0.0
        self._bad = bad
        self.bad_commands += bad

    def _receive_until(self, deadline_ns: int) -> None:
        while True:
            remaining = deadline_ns - time.perf_counter_ns()
            if remaining <= 0:
                return
            if self._master < 0 or self.tick < self._silent_until:
                time.sleep(remaining * 1e-9)
                return
            ready, _, _ = select.select([self._master], [], [], remaining * 1e-9)
            if not ready:
                return
            try:
                data = os.read(self._master, 4096)
            except OSError:  # EIO: no process has the port open now; any other error: the byte is lost, go on
                time.sleep(max(0, deadline_ns - time.perf_counter_ns()) * 1e-9)
                return
            replies = self.exchange(data)
            if replies:
                self._write(replies)

    def _drive_commands(self) -> list[float] | None:
        """The commands (A or V) of the tick that begins; ``None`` on the first tick after a
        restart, which only samples."""
        if self._fresh:
            self._fresh = False
            return None
        live = self._kicked_tick >= 0 and self._enabled and not self._tripped
        if live and self.device.tick - self._kicked_tick > self._watchdog_ticks:
            self._tripped = True
            self.watchdog_trips += 1
            live = False
        return self._command if live else self._off

    def _status(self, tick: int, axes: list[tuple[int, int, int, int, int]]) -> bytes:
        """The STATUS frame of the tick's readings (per axis as :func:`~haptics.link.protocol.encode_status`)."""
        flags = (p.WATCHDOG if self._tripped else 0) | (p.BAD_COMMAND if self._bad else 0) | (
            p.ENABLED if self._enabled and not self._tripped and self._kicked_tick >= 0 else 0)
        return p.encode_frame(p.MessageType.STATUS, tick,
                              p.encode_status(tick * self._period_us, self._ack, flags, axes))

    # -- one tick -----------------------------------------------------------------------------

    def exchange(self, data: bytes) -> bytes:
        """The board takes received bytes (HELLO, PING, COMMAND, ...); returns its answers (INFO,
        PONG) to send. With :meth:`step`, runs the board without a port (tests, lockstep)."""
        self._take_bytes(data)
        out = bytes(self._replies)
        self._replies.clear()
        return out

    def step(self) -> bytes:
        """One tick without the port: the drive, the plant stepped, the STATUS frame of its sample."""
        command = self._drive_commands()
        if command is not None:
            self.device.write(command)
        return self._status(self.device.tick, self.readings())

    def readings(self) -> list[tuple[int, int, int, int, int]]:
        """The plant's sensors as the board's HAL reads them: counts, ADC codes, edge time, flags."""
        axes = []
        (i_scale, _, i_zero), (v_scale, _, v_zero) = self._current, self._voltage
        for s in self.device.read():
            edge = s.edge_t_s
            axis_flags = (p.CURRENT_RAIL if s.status & STATUS_CURRENT_SATURATED else 0) | (
                p.VOLTAGE_RAIL if s.status & STATUS_VOLTAGE_SATURATED else 0) | (
                p.EDGE_VALID if edge > -math.inf else 0)
            axes.append((s.counts, _code(s.current_A, i_scale, i_zero), _code(s.voltage_V, v_scale, v_zero),
                         round(edge * 1e6) if edge > -math.inf else 0, axis_flags))
        return axes

    def _tick(self) -> None:
        frame = self.step()
        tick = self.device.tick
        injection = self._injection(tick)
        if self._plugged_at >= 0 and tick >= self._plugged_at:
            self._plugged_at = -1
            self.open()
        if self._master < 0 or tick < self._silent_until or injection is LinkInjection.DROP:
            return
        self._write(frame, corrupt=injection is LinkInjection.CORRUPT)

    def _injection(self, tick: int) -> LinkInjection | None:
        if not self._armed:
            return None
        for i, inj in enumerate(self.params.injections):
            if inj.tick == tick and i not in self._fired:
                self._fired.add(i)
                ticks = round(inj.duration_s / self.config.simulation.tick_s)
                if inj.kind is LinkInjection.STALL:
                    self._silent_until = tick + ticks
                elif inj.kind is LinkInjection.UNPLUG:
                    self.close()
                    self._plugged_at = tick + ticks
                return inj.kind
        return None

    def serve(self, should_stop: Callable[[], bool]) -> dict[str, int]:
        """Run the board until ``should_stop()``; returns its counters."""
        period = round(self.config.simulation.tick_s * 1e9)
        deadline = time.perf_counter_ns() + period
        while not should_stop():
            self._receive_until(deadline)
            now = time.perf_counter_ns()
            if now - deadline > period:
                skipped = (now - deadline) // period
                self.overruns += 1
                self.skipped_periods += skipped
                deadline += skipped * period
            self._tick()
            deadline += period
        return self.counters()

    def counters(self) -> dict[str, int]:
        """Ticks since the last restart, frames sent and not, commands taken, watchdog trips, overruns."""
        return {"ticks": self.tick, "frames_sent": self.frames_sent, "unsent": self.unsent,
                "commands": self.commands, "bad_commands": self.bad_commands,
                "watchdog_trips": self.watchdog_trips, "overruns": self.overruns,
                "skipped_periods": self.skipped_periods}

