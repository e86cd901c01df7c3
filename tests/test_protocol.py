"""The serial protocols' encoders and parsers (docs/protocol.md), fuzzed: no crash, no hang.

Every parser is fed arbitrary bytes; the only outcomes allowed are a value, a documented `E`
reply, a `ProtocolError`, or (for the frame scanner) dropped bytes and a resynchronisation.
Tests that depend on the CRC-16 not colliding by chance (probability 2**-16 per corrupt
candidate) run derandomized, so they are deterministic.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forcetrace.errors import ProtocolError
from forcetrace.hardware import protocol as p

units = st.integers(p.UNITS_MIN, p.UNITS_MAX)
counts6 = st.lists(st.integers(-32768, 32767), min_size=6, max_size=6).map(lambda c: np.array(c, np.int16))
frames = st.tuples(st.integers(0, 255), st.integers(0, 255), counts6)
garbage_without_sync = st.binary(max_size=60).map(lambda b: b.replace(b"\xa5", b""))


def chunked(data: bytes, cuts: list[int]) -> list[bytes]:
    """`data` cut at the given (sorted, deduplicated) positions."""
    edges = [0, *sorted({c % (len(data) + 1) for c in cuts}), len(data)]
    return [data[a:b] for a, b in zip(edges, edges[1:])]


@given(st.lists(units, min_size=5, max_size=5))
def test_move_command_round_trips(set_points):
    line = p.encode_command(p.Command("MJ", tuple(set_points)))
    assert line.endswith(b"\n") and len(line) <= p.MAX_LINE_BYTES + 1
    assert p.parse_command(line) == p.Command("MJ", tuple(set_points))


@given(st.lists(units, min_size=5, max_size=5), st.floats(0, 1e6), st.sampled_from(list(p.ErrorCode)),
       st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), max_size=120))
def test_replies_round_trip(joint_units, seconds, code, text):
    assert p.parse_reply(p.encode_reply(p.Reply("J", units=tuple(joint_units)))).units == tuple(joint_units)
    assert p.parse_reply(p.encode_reply(p.Reply("T", seconds=seconds))).seconds == pytest.approx(seconds, abs=1e-6)
    error = p.parse_reply(p.encode_reply(p.error_reply(code, text)))
    assert error.kind == "E" and error.code == code and len(p.encode_reply(p.error_reply(code, text))) <= 81
    assert p.parse_reply(b"S LOCKED\r\n").text == "LOCKED"
    assert p.parse_reply(b"OK\n").kind == "OK"


@given(st.binary(max_size=200))
def test_command_parser_answers_every_byte_string(line):
    result = p.parse_command(line)
    assert isinstance(result, (p.Command, p.Reply))
    if isinstance(result, p.Reply):
        assert result.kind == "E" and result.code in {1, 2, 3}
    else:
        assert result.name in p.ARM_COMMANDS and len(result.args) == p.ARM_COMMANDS[result.name]


@given(st.binary(max_size=200))
def test_reply_parser_raises_only_protocol_error(line):
    try:
        reply = p.parse_reply(line)
    except ProtocolError:
        return
    assert reply.kind in {"OK", "J", "S", "T", "E"}


@pytest.mark.parametrize("line, code", [(b"XX", 1), (b"MJ 1 2 3", 2), (b"MJ 1 2 3 4 +5", 2),
                                        (b"MJ 1 2 3 4 1_0", 2), (b"MJ 0 0 0 0 40000", 3), (b"RJ 1", 2)])
def test_bad_commands_get_their_documented_codes(line, code):
    assert p.parse_command(line).code == code


def test_overlong_lines_are_refused_both_ways():
    with pytest.raises(ProtocolError, match="longer than 80"):
        p.encode_reply(p.Reply("S", text="X" * 90))
    buffer = p.LineBuffer()
    assert buffer.feed(b"RJ" + b" " * 100 + b"\nST\n") == [None, b"ST"]


@given(st.lists(st.one_of(st.binary(max_size=30).map(lambda b: b.replace(b"\n", b"")),
                          st.binary(min_size=81, max_size=200).map(lambda b: b.replace(b"\n", b"x"))),
                max_size=8),
       st.lists(st.integers(0, 2000), max_size=10))
def test_line_buffer_is_independent_of_how_bytes_arrive(lines, cuts):
    stream = b"".join(line + b"\n" for line in lines)
    expected = [None if len(line) > 80 else line for line in lines if line]
    buffer = p.LineBuffer(terminators=b"\n")
    received = [out for chunk in chunked(stream, cuts) for out in buffer.feed(chunk)]
    assert received == expected


def test_crc16_is_the_xmodem_check_value():
    assert p.crc16(b"123456789") == 0x31C3  # CRC-16/XMODEM catalogue check value


@given(frames)
def test_frame_round_trips(frame):
    counter, status, counts = frame
    data = p.encode_frame(counter, counts, status=status)
    assert len(data) == p.FRAME_SIZE and data[:2] == p.FRAME_SYNC
    decoded = p.decode_frame(data)
    assert (decoded.counter, decoded.status) == (counter, status)
    np.testing.assert_array_equal(decoded.counts, counts)


def test_counts_are_big_endian_int16_and_scaled_in_hundredths_of_an_ounce():
    data = p.encode_frame(7, np.array([1, -2, 256, 0, 0, -32768]))
    assert data[4:6] == b"\x00\x01" and data[6:8] == b"\xff\xfe" and data[8:10] == b"\x01\x00"
    assert p.counts_to_wrench(np.array([100, 0, 0, 100, 0, 0]))[[0, 3]] == pytest.approx(
        [0.278013851, 0.278013851 * 0.0254], rel=1e-12)
    counts, saturated = p.wrench_to_counts(np.array([1000.0, 0, 0, 0, 0, 0]))
    assert saturated and counts[0] == 32767


@given(frames, st.integers(0, p.FRAME_SIZE * 8 - 1))
def test_a_flipped_bit_is_never_accepted(frame, bit):
    data = bytearray(p.encode_frame(frame[0], frame[2], status=frame[1]))
    data[bit // 8] ^= 1 << (bit % 8)
    with pytest.raises(ProtocolError):
        p.decode_frame(bytes(data))


@settings(derandomize=True)
@given(st.lists(st.tuples(garbage_without_sync, frames), min_size=1, max_size=6), garbage_without_sync,
       st.lists(st.integers(0, 1000), max_size=12))
def test_scanner_finds_every_frame_between_garbage_however_bytes_arrive(parts, tail, cuts):
    sent = [p.encode_frame(c, counts, status=s) for _, (c, s, counts) in parts]
    stream = b"".join(g + f for (g, _), f in zip(parts, sent)) + tail
    scanner = p.FrameScanner()
    found = [f for chunk in chunked(stream, cuts) for f in scanner.feed(chunk)]
    assert [(f.counter, f.status, f.counts.tolist()) for f in found] == [
        (c, s, counts.tolist()) for _, (c, s, counts) in parts]
    assert scanner.dropped_bytes == sum(len(g) for g, _ in parts) + len(tail)


@settings(derandomize=True)
@given(frames, frames, st.integers(1, p.FRAME_SIZE - 1))
def test_scanner_resyncs_after_a_torn_frame(torn, whole, kept):
    torn_bytes = p.encode_frame(torn[0], torn[2], status=torn[1])[:kept]
    scanner = p.FrameScanner()
    found = scanner.feed(torn_bytes + p.encode_frame(whole[0], whole[2], status=whole[1]))
    assert len(found) == 1 and found[0].counter == whole[0]
    np.testing.assert_array_equal(found[0].counts, whole[2])
    assert scanner.dropped_bytes == kept and scanner.pending == 0


@given(st.binary(max_size=400), st.lists(st.integers(0, 400), max_size=8))
def test_scanner_on_random_bytes_keeps_bounded_state_and_returns_only_valid_frames(stream, cuts):
    scanner, found = p.FrameScanner(), 0
    for chunk in chunked(stream, cuts):
        for frame in scanner.feed(chunk):
            assert frame.counts.shape == (6,) and frame.counts.dtype == np.int16
            found += 1
        assert scanner.pending < p.FRAME_SIZE
    assert scanner.dropped_bytes + scanner.pending + p.FRAME_SIZE * found == len(stream)


def test_scanner_reports_a_text_error_line_among_skipped_bytes():
    scanner = p.FrameScanner()
    assert scanner.feed(b"\x00E 7 not initialised, send OP, FT\r\n") == []
    error = scanner.error_line()
    assert error is not None and error.code == p.ErrorCode.NOT_INITIALISED
