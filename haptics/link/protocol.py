"""The device link protocol (version 1): frames, CRC-16, messages, and a resynchronising parser.

A board with one or two motor axes talks to the host over a serial port (USB CDC). Every frame,
in either direction, little-endian::

    offset  size  field
    0       2     sync: 0xAA then 0x55
    2       1     type (MessageType)
    3       1     payload length N (fixed per type, see LENGTHS)
    4       2     sequence number, uint16
    6       N     payload
    6 + N   2     CRC-16/CCITT-FALSE of bytes 2 .. 5 + N (type, length, sequence, payload), uint16

CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, no reflection, no final XOR; its
check value (the CRC of the ASCII bytes ``123456789``) is 0x29B1.

Sequence numbers. A STATUS frame carries the board's tick number modulo 2^16 (a number missing
at the host is a tick whose frame was lost); a COMMAND frame carries the host's command counter
modulo 2^16, one more per command. Other frames carry the sender's current counter, unchanged.

Messages (payload layouts as :mod:`struct` formats, ``<`` little-endian):

* ``HELLO`` (host to board), ``<BB``: protocol version, flags (bit 0 ``RESTART``: the board
  restarts its tick counter, clock and encoder counts at zero). The board answers ``INFO``.
* ``INFO`` (board to host), ``<BBHHBB2x`` then ``<fff`` then per axis ``<Iffff``: protocol version,
  axes, frame period (us), watchdog (ms), drive (``DRIVE_DUTY`` or ``DRIVE_CURRENT``), features (bit
  0 ``FEATURE_RENDER``: the board takes RENDER; 0 on a board without it), two pad bytes; supply
  (V), current limit (A), current command LSB (A); per axis counts per revolution, current ADC
  scale (A per code) and offset (A at code 0), voltage ADC scale (V per code) and
  offset (V at code 0). A reading is ``offset + scale * code``. :func:`check_info` says what
  values a board can send.
* ``COMMAND`` (host to board), ``<B`` then per axis ``<Bh``: flags (bit 0 ``ENABLE``, bit 1
  ``KICK``: feeds the watchdog); per axis mode (``MODE_OFF``, ``MODE_DUTY``, ``MODE_CURRENT``) and
  value (duty in 1/32767 of the supply, or current in command LSBs). On a board with
  ``FEATURE_RENDER``, mode ``MODE_RENDER`` drives the axis with the board's own rendering of the
  scene RENDER set (the value is ignored); without a scene, or on a board without the feature, it
  is refused like a mode the board does not drive.
* ``STATUS`` (board to host, one per tick), ``<IHB`` then per axis ``<iHHIB``: board time (us,
  wraps at 2^32), the sequence number of the last command applied, board flags (``WATCHDOG``:
  tripped, motors off; ``ENABLED``: motors driven; ``BAD_COMMAND``: the last command or RENDER was
  refused; ``RENDER_FAULT``: a rendering axis is held at zero torque by a fault);
  per axis encoder counts (int32), current and voltage ADC readings (uint16), time of the last
  encoder edge (us, board clock) and axis flags (``CURRENT_RAIL``, ``VOLTAGE_RAIL``: a conversion
  hit an ADC rail; ``EDGE_VALID``: an edge has been seen).
* ``PING`` (host to board) and ``PONG`` (board to host), ``<I``: a token, echoed at once.
* ``RENDER`` (host to board, boards with ``FEATURE_RENDER``), ``<BBbx`` then ``<fff``: scene
  (``SCENE_NONE``, ``SCENE_WALL``, ``SCENE_DAMPER``), velocity source (``SOURCE_ENCODER``,
  ``SOURCE_CURRENT``: the paper's method 1), wall direction (+1 or -1), a pad byte; wall angle at
  the handle (rad), stiffness K (N m/rad), damping B (N m s/rad). The board renders it on every axis
  commanded ``MODE_RENDER``, at its own tick with its own estimate, and goes on streaming STATUS;
  the watchdog still needs kicking COMMAND frames (a lost host stops the board). A scene, source or
  direction out of range, or a non-finite value, is refused (``BAD_COMMAND``).

Versioning: the version is one byte, sent in HELLO and INFO; a host speaks to a board of its own
version only. A change of any layout above is a new version. RENDER, ``MODE_RENDER``,
``RENDER_FAULT`` and the features byte extend version 1 compatibly: a board without them sends
features 0 (the pad byte it always sent), skips a RENDER frame as an unknown type and refuses
``MODE_RENDER``; every other frame is unchanged.
"""

from __future__ import annotations

import binascii
import enum
import math
import struct
from typing import NamedTuple

from estimation.errors import ConfigError

__all__ = [
    "LENGTHS", "PROTOCOL_VERSION", "SYNC", "BoardInfo", "CommandFrame", "Frame", "FrameParser", "MessageType",
    "ProtocolError",
    "check_info", "crc16", "decode_info", "encode_command", "encode_frame", "encode_info", "encode_render",
    "encode_status", "status_length", "wrap_int32",
]

PROTOCOL_VERSION = 1
SYNC = b"\xaa\x55"
HEADER = struct.Struct("<2sBBH")
CRC = struct.Struct("<H")
_SEQ = struct.Struct("<H")
#: Bytes around a payload: header and CRC.
OVERHEAD = HEADER.size + CRC.size

# HELLO flags
RESTART = 0x01
# COMMAND flags and axis modes
ENABLE, KICK = 0x01, 0x02
MODE_OFF, MODE_DUTY, MODE_CURRENT, MODE_RENDER = 0, 1, 2, 3
#: Full-scale duty value (duty 1.0).
DUTY_FULL = 32767
# INFO drive
DRIVE_DUTY, DRIVE_CURRENT = MODE_DUTY, MODE_CURRENT
# INFO features
FEATURE_RENDER = 0x01
# RENDER scenes and velocity sources
SCENE_NONE, SCENE_WALL, SCENE_DAMPER = 0, 1, 2
SOURCE_ENCODER, SOURCE_CURRENT = 0, 1
# STATUS board flags and axis flags
WATCHDOG, ENABLED, BAD_COMMAND, RENDER_FAULT = 0x01, 0x02, 0x04, 0x08
CURRENT_RAIL, VOLTAGE_RAIL, EDGE_VALID = 0x01, 0x02, 0x04

HELLO = struct.Struct("<BB")
INFO_HEAD = struct.Struct("<BBHHBB2xfff")
INFO_AXIS = struct.Struct("<Iffff")
COMMAND_HEAD = struct.Struct("<B")
COMMAND_AXIS = struct.Struct("<Bh")
STATUS_HEAD = struct.Struct("<IHB")
STATUS_AXIS = struct.Struct("<iHHIB")
PING = struct.Struct("<I")
RENDER = struct.Struct("<BBbxfff")
#: Axes a board may have.
MAX_AXES = 2


class MessageType(enum.IntEnum):
    """Frame types: host to board below 0x80, board to host from 0x80."""

    HELLO = 0x01
    COMMAND = 0x02
    PING = 0x03
    RENDER = 0x04
    INFO = 0x81
    STATUS = 0x82
    PONG = 0x83


def status_length(axes: int) -> int:
    """Payload bytes of a STATUS frame of ``axes`` axes."""
    return STATUS_HEAD.size + axes * STATUS_AXIS.size


def _per_axis(head: struct.Struct, axis: struct.Struct) -> frozenset[int]:
    return frozenset(head.size + n * axis.size for n in range(1, MAX_AXES + 1))


#: The payload lengths each type may have (one or two axes).
LENGTHS: dict[int, frozenset[int]] = {
    MessageType.HELLO: frozenset({HELLO.size}),
    MessageType.COMMAND: _per_axis(COMMAND_HEAD, COMMAND_AXIS),
    MessageType.PING: frozenset({PING.size}),
    MessageType.RENDER: frozenset({RENDER.size}),
    MessageType.INFO: _per_axis(INFO_HEAD, INFO_AXIS),
    MessageType.STATUS: _per_axis(STATUS_HEAD, STATUS_AXIS),
    MessageType.PONG: frozenset({PING.size}),
}


class ProtocolError(ConfigError):
    """A frame that is well formed (its CRC checked) but says something no board can: the field
    (``board INFO current_lsb_A``), its value and what was expected."""


def crc16(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (``crc16(b"123456789") == 0x29B1``)."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode_frame(kind: int, seq: int, payload: bytes) -> bytes:
    """One frame: sync, header, ``payload``, CRC."""
    body = HEADER.pack(SYNC, kind, len(payload), seq & 0xFFFF)[2:] + payload
    return SYNC + body + CRC.pack(crc16(body))


class Frame(NamedTuple):
    """A frame whose CRC checked: its type, sequence number and payload."""

    kind: int
    seq: int
    payload: bytes


class FrameParser:
    """Cuts frames out of a byte stream, whatever it holds.

    :meth:`feed` bytes as they come, then call :meth:`next_frame` until it returns ``None``. Bytes
    before a sync word, a header whose type or length is not in :data:`LENGTHS`, and a frame
    whose CRC fails are skipped one byte at a time, so the parser finds the next valid frame
    however the stream was cut or corrupted. It never raises, and each call either returns a
    frame, returns ``None`` (more bytes needed), or discards at least one byte: it cannot hang.
    The buffer holds at most one frame's worth of bytes plus what was fed since.

    Attributes
    ----------
    crc_errors : int
        Frames whose CRC failed.
    discarded_bytes : int
        Bytes skipped while looking for a frame (including those of CRC errors).
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.crc_errors = 0
        self.discarded_bytes = 0

    def reset(self) -> None:
        """Drop buffered bytes (counters are kept)."""
        self._buf.clear()

    def feed(self, data: bytes) -> None:
        """Append received bytes."""
        self._buf += data

    @property
    def buffered(self) -> int:
        """Bytes held, not yet parsed."""
        return len(self._buf)

    def next_frame(self) -> Frame | None:
        """The next valid frame in the buffer, or ``None`` if it needs more bytes."""
        buf = self._buf
        while True:
            start = buf.find(SYNC)
            if start < 0:
                # keep a last 0xAA: it may begin a sync word
                keep = 1 if buf[-1:] == SYNC[:1] else 0
                self.discarded_bytes += len(buf) - keep
                del buf[:len(buf) - keep]
                return None
            if start:
                self.discarded_bytes += start
                del buf[:start]
            if len(buf) < HEADER.size:
                return None
            kind, length = buf[2], buf[3]
            allowed = LENGTHS.get(kind)
            if allowed is None or length not in allowed:
                self.discarded_bytes += 1
                del buf[:1]
                continue
            end = HEADER.size + length
            if len(buf) < end + CRC.size:
                return None
            if crc16(memoryview(buf)[2:end]) != buf[end] | buf[end + 1] << 8:
                self.crc_errors += 1
                self.discarded_bytes += 1
                del buf[:1]
                continue
            frame = Frame(kind, buf[4] | buf[5] << 8, bytes(buf[HEADER.size:end]))
            del buf[:end + CRC.size]
            return frame


class BoardInfo(NamedTuple):
    """What a board says of itself in INFO (see the module docstring); per-axis fields are tuples.
    ``features`` (last, so that older code building one need not give it) is 0 or ``FEATURE_RENDER``."""

    version: int
    axes: int
    period_us: int
    watchdog_ms: int
    drive: int
    supply_V: float
    current_limit_A: float
    current_lsb_A: float
    counts_per_rev: tuple[int, ...]
    current_scale_A: tuple[float, ...]
    current_offset_A: tuple[float, ...]
    voltage_scale_V: tuple[float, ...]
    voltage_offset_V: tuple[float, ...]
    features: int = 0


def encode_info(info: BoardInfo) -> bytes:
    """The payload of INFO."""
    out = INFO_HEAD.pack(info.version, info.axes, info.period_us, info.watchdog_ms, info.drive, info.features,
                         info.supply_V, info.current_limit_A, info.current_lsb_A)
    for j in range(info.axes):
        out += INFO_AXIS.pack(info.counts_per_rev[j], info.current_scale_A[j], info.current_offset_A[j],
                              info.voltage_scale_V[j], info.voltage_offset_V[j])
    return out


def decode_info(payload: bytes) -> BoardInfo:
    """INFO's payload as a :class:`BoardInfo` (its values as sent: :func:`check_info` judges them).

    Raises
    ------
    ProtocolError
        If its axis count is not the number of axes its length holds.
    """
    *head, features, supply, limit, lsb = INFO_HEAD.unpack_from(payload)
    axes = head[1]
    held = (len(payload) - INFO_HEAD.size) // INFO_AXIS.size
    if axes != held or len(payload) != INFO_HEAD.size + axes * INFO_AXIS.size:
        raise ProtocolError("board INFO axes", axes, f"{held}, the axes its {len(payload)} bytes hold")
    per_axis = [INFO_AXIS.unpack_from(payload, INFO_HEAD.size + j * INFO_AXIS.size) for j in range(axes)]
    columns = list(zip(*per_axis, strict=True))
    return BoardInfo(*head, supply, limit, lsb, *(tuple(c) for c in columns), features)


def check_info(info: BoardInfo) -> None:
    """Refuse an INFO that no board can send: the first impossible field, named.

    What a board of protocol version 1 must say of itself: 1 to ``MAX_AXES`` axes; a frame period
    of at least 1 us and a watchdog of at least 1 ms; a drive of ``DRIVE_DUTY`` or
    ``DRIVE_CURRENT``; a finite supply and current limit above zero; in current drive, a current
    command LSB above zero and no more than the current limit (a command of one LSB is within
    the limit); per axis at least 1 count per revolution, and ADC scales that are finite and
    nonzero (a reading that moves with its code; negative for a sensor wired the other way) with
    finite offsets. Unknown feature bits are ignored (later extensions of the version).

    Raises
    ------
    ProtocolError
        Naming the field (``board INFO current_lsb_A``, ``board INFO counts_per_rev[0]``), its value
        and what was expected.
    """
    if not 1 <= info.axes <= MAX_AXES:
        raise ProtocolError("board INFO axes", info.axes, f"1 to {MAX_AXES}")
    if info.period_us < 1:
        raise ProtocolError("board INFO period_us", info.period_us, "a frame period of at least 1 us")
    if info.watchdog_ms < 1:
        raise ProtocolError("board INFO watchdog_ms", info.watchdog_ms, "a watchdog of at least 1 ms")
    if info.drive not in (DRIVE_DUTY, DRIVE_CURRENT):
        raise ProtocolError("board INFO drive", info.drive, f"{DRIVE_DUTY} (duty) or {DRIVE_CURRENT} (current)")
    for name, unit in (("supply_V", "V"), ("current_limit_A", "A")):
        value = getattr(info, name)
        if not (math.isfinite(value) and value > 0.0):
            raise ProtocolError(f"board INFO {name}", value, f"a finite number > 0 ({unit})")
    lsb, limit = info.current_lsb_A, info.current_limit_A
    if info.drive == DRIVE_CURRENT and not (math.isfinite(lsb) and 0.0 < lsb <= limit):
        raise ProtocolError("board INFO current_lsb_A", lsb,
                            f"a current command LSB > 0 A and at most the board's current limit ({limit:g} A)")
    for j in range(info.axes):
        if info.counts_per_rev[j] < 1:
            raise ProtocolError(f"board INFO counts_per_rev[{j}]", info.counts_per_rev[j],
                                "at least 1 count per revolution")
        for name in ("current_scale_A", "voltage_scale_V"):
            value = getattr(info, name)[j]
            if not (math.isfinite(value) and value != 0.0):
                raise ProtocolError(f"board INFO {name}[{j}]", value, "a finite nonzero number (per ADC code)")
        for name in ("current_offset_A", "voltage_offset_V"):
            value = getattr(info, name)[j]
            if not math.isfinite(value):
                raise ProtocolError(f"board INFO {name}[{j}]", value, "a finite number (the reading at code 0)")


def encode_command(flags: int, modes: list[int], values: list[int]) -> bytes:
    """The payload of COMMAND."""
    out = COMMAND_HEAD.pack(flags)
    for mode, value in zip(modes, values, strict=True):
        out += COMMAND_AXIS.pack(mode, value)
    return out


class CommandFrame:
    """A COMMAND frame for ``axes`` axes built in place, for a host's 1 kHz writes: one buffer, no
    new bytes per tick. :meth:`fill` gives the same bytes as ``encode_frame(COMMAND, seq,
    encode_command(flags, modes, values))`` (tested)."""

    def __init__(self, axes: int) -> None:
        n = COMMAND_HEAD.size + axes * COMMAND_AXIS.size
        self.buffer = bytearray(HEADER.size + n + CRC.size)
        HEADER.pack_into(self.buffer, 0, SYNC, MessageType.COMMAND, n, 0)
        self._body = memoryview(self.buffer)[2:HEADER.size + n]  # what the CRC covers
        self._crc_at = HEADER.size + n
        self._axes = range(axes)

    def fill(self, seq: int, flags: int, modes: list[int], values: list[int]) -> bytearray:
        """The frame with this sequence number, flags and per-axis modes and values."""
        buf = self.buffer
        _SEQ.pack_into(buf, 4, seq & 0xFFFF)
        COMMAND_HEAD.pack_into(buf, HEADER.size, flags)
        at = HEADER.size + COMMAND_HEAD.size
        for j in self._axes:
            COMMAND_AXIS.pack_into(buf, at + j * COMMAND_AXIS.size, modes[j], values[j])
        CRC.pack_into(buf, self._crc_at, binascii.crc_hqx(self._body, 0xFFFF))
        return buf


def encode_render(scene: int, source: int, direction: int, angle_rad: float, stiffness_Nm_rad: float,
                  damping_Nms_rad: float) -> bytes:
    """The payload of RENDER (see the module docstring)."""
    return RENDER.pack(scene, source, direction, angle_rad, stiffness_Nm_rad, damping_Nms_rad)


def wrap_int32(x: int) -> int:
    """``x`` modulo 2^32 as a signed 32-bit integer (how a board's counter wraps)."""
    return (x + 0x80000000) % 0x100000000 - 0x80000000


def encode_status(t_us: int, ack: int, flags: int, axes: list[tuple[int, int, int, int, int]]) -> bytes:
    """The payload of STATUS; ``axes`` holds per axis (counts, current code, voltage code, edge us, flags)."""
    out = STATUS_HEAD.pack(t_us & 0xFFFFFFFF, ack & 0xFFFF, flags)
    for counts, current, voltage, edge, axis_flags in axes:
        out += STATUS_AXIS.pack(wrap_int32(counts), current, voltage, edge & 0xFFFFFFFF, axis_flags)
    return out
