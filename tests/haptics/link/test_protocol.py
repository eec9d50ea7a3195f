"""The link protocol: CRC, frame layout, messages, and the resynchronising parser (property-based)."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from haptics.link import protocol as p

# a parser run is microseconds: the deadline only catches a hang or a quadratic blow-up
FAST = settings(max_examples=300, deadline=200)


def test_crc_is_ccitt_false_with_its_check_value():
    assert p.crc16(b"123456789") == 0x29B1
    assert p.crc16(b"") == 0xFFFF


def test_frame_layout_byte_by_byte():
    frame = p.encode_frame(p.MessageType.PING, 0x1234, b"\x01\x02\x03\x04")
    assert frame[:2] == b"\xaa\x55"
    assert frame[2] == 0x03 and frame[3] == 4
    assert frame[4:6] == b"\x34\x12"  # little-endian sequence
    assert frame[6:10] == b"\x01\x02\x03\x04"
    assert struct.unpack("<H", frame[10:12])[0] == p.crc16(frame[2:10])
    assert len(frame) == p.OVERHEAD + 4


def test_status_and_command_sizes():
    assert p.status_length(1) == 20 and p.status_length(2) == 33
    assert len(p.encode_command(p.ENABLE | p.KICK, [p.MODE_CURRENT], [100])) == 4
    assert p.LENGTHS[p.MessageType.INFO] == frozenset({42, 62})


def test_info_round_trip_and_a_bad_length():
    info = p.BoardInfo(version=1, axes=2, period_us=1000, watchdog_ms=50, drive=p.DRIVE_CURRENT, supply_V=24.0,
                       current_limit_A=3.0, current_lsb_A=0.5, counts_per_rev=(4096, 1024),
                       current_scale_A=(0.25, 0.5), current_offset_A=(-13.5, -1.0), voltage_scale_V=(0.125, 2.0),
                       voltage_offset_V=(-25.0, -4.0))  # values exact in float32
    assert p.decode_info(p.encode_info(info)) == info
    payload = p.encode_info(info)
    with pytest.raises(p.ProtocolError, match="board INFO axes = 2: expected 1, the axes its 42 bytes hold"):
        p.decode_info(payload[:42])
    p.check_info(info)  # a board can say all this


def test_counts_wrap_as_int32():
    assert p.wrap_int32(2**31) == -(2**31)
    assert p.wrap_int32(-(2**31) - 1) == 2**31 - 1
    payload = p.encode_status(2**32 + 5, 7, 0, [(2**31 + 3, 1, 2, 3, 0)])
    assert p.STATUS_HEAD.unpack_from(payload) == (5, 7, 0)
    assert p.STATUS_AXIS.unpack_from(payload, p.STATUS_HEAD.size)[0] == -(2**31) + 3


def _status_frame(seq: int) -> bytes:
    return p.encode_frame(p.MessageType.STATUS, seq, p.encode_status(seq * 1000, seq, 0, [(seq, 2048, 2048, 0, 0)]))


def _parse(parser: p.FrameParser, data: bytes, chunks: list[int]) -> list[p.Frame]:
    """Feed ``data`` cut at ``chunks`` and collect every frame."""
    frames = []
    at = 0
    for size in [*chunks, len(data)]:
        parser.feed(data[at:at + size])
        at += size
        while (frame := parser.next_frame()) is not None:
            frames.append(frame)
        if at >= len(data):
            break
    return frames


@FAST
@given(st.binary(max_size=600), st.lists(st.integers(1, 64), max_size=20))
def test_arbitrary_bytes_never_raise_and_the_buffer_stays_bounded(data, chunks):
    parser = p.FrameParser()
    for frame in _parse(parser, data, chunks):
        assert frame.kind in p.LENGTHS and len(frame.payload) in p.LENGTHS[frame.kind]
    # what is left can only be the start of one frame: header, the longest payload, CRC
    assert parser.buffered < p.OVERHEAD + 255


@FAST
@given(st.binary(max_size=400), st.integers(0, 0xFFFF), st.lists(st.integers(1, 64), max_size=20))
def test_the_parser_resynchronises_on_the_next_valid_frames(garbage, seq, chunks):
    """After any garbage (a torn frame, noise, a fake header) the next two valid frames come out."""
    parser = p.FrameParser()
    frames = _parse(parser, garbage + _status_frame(seq) + _status_frame(seq + 1), chunks)
    assert frames[-2:] == [p.Frame(p.MessageType.STATUS, seq & 0xFFFF, _status_frame(seq)[6:-2]),
                           p.Frame(p.MessageType.STATUS, (seq + 1) & 0xFFFF, _status_frame(seq + 1)[6:-2])]


@FAST
@given(st.integers(p.HEADER.size, p.HEADER.size + p.status_length(1) + 1), st.integers(1, 255))
def test_a_corrupted_byte_is_a_crc_error_and_the_next_frame_still_parses(position, flip):
    """One byte changed anywhere after the sync word: the frame is refused (never a wrong frame
    delivered) and the following one parses."""
    frame = bytearray(_status_frame(10))
    frame[position] ^= flip
    parser = p.FrameParser()
    frames = _parse(parser, bytes(frame) + _status_frame(11), [])
    assert [f.seq for f in frames] == [11]


def test_a_changed_header_byte_is_skipped_without_waiting_for_a_long_payload():
    """A corrupted length is refused at the header (lengths are fixed per type), so the parser
    does not sit waiting for 255 bytes that are not coming."""
    frame = bytearray(_status_frame(3))
    frame[3] = 255
    parser = p.FrameParser()
    parser.feed(bytes(frame))
    assert parser.next_frame() is None
    parser.feed(_status_frame(4))
    assert parser.next_frame().seq == 4


@settings(max_examples=200, deadline=None)
@given(axes=st.integers(1, 2), seq=st.integers(0, 0xFFFF), flags=st.integers(0, 3),
       modes=st.lists(st.integers(0, 2), min_size=2, max_size=2),
       values=st.lists(st.integers(-p.DUTY_FULL, p.DUTY_FULL), min_size=2, max_size=2))
def test_the_in_place_command_frame_is_the_encoded_one(axes, seq, flags, modes, values):
    """The host's preallocated COMMAND frame, refilled tick after tick, is byte for byte the
    frame the encoder builds, and parses back to its fields."""
    frame = p.CommandFrame(axes)
    frame.fill((seq + 1) & 0xFFFF, 3 - flags, modes[::-1][:axes], values[::-1][:axes])  # a tick before
    built = frame.fill(seq, flags, modes[:axes], values[:axes])
    assert bytes(built) == p.encode_frame(p.MessageType.COMMAND, seq, p.encode_command(flags, modes[:axes],
                                                                                     values[:axes]))
    parser = p.FrameParser()
    parser.feed(bytes(built))
    parsed = parser.next_frame()
    assert parsed is not None and parsed.kind == p.MessageType.COMMAND and parsed.seq == seq
