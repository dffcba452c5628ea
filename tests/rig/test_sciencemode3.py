"""ScienceMode 3 codec: hand-derived frames, CRC, stuffing, round trips, malformed input, resync."""

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hapc_drake.rig.codecs import sciencemode3 as sm3
from hapc_drake.rig.codecs.sciencemode3 import (
    Command,
    DecodeError,
    DecodeErrorKind,
    FieldError,
    Frame,
    HighVoltage,
    LlChannelConfig,
    LlInit,
    Point,
    Result,
    StreamDecoder,
    biphasic_pulse,
    crc16_xmodem,
    decode,
    decode_frame,
    encode,
    encode_frame,
    stuff,
    unstuff,
)

FAST = settings(
    max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow]
)


def crc_bitwise(data: bytes) -> int:
    """Reference CRC-16/XMODEM, one bit at a time, independent of the codec's."""
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


# ---------------------------------------------------------------------------------------------
# CRC and stuffing


def test_crc_check_value():
    assert crc16_xmodem(b"123456789") == 0x31C3
    assert crc_bitwise(b"123456789") == 0x31C3
    assert crc16_xmodem(b"") == 0


@given(st.binary(max_size=300))
@FAST
def test_crc_matches_bitwise_reference(data):
    assert crc16_xmodem(data) == crc_bitwise(data)


def test_stuffing_of_the_three_special_bytes():
    assert stuff(b"\xf0") == b"\x81\xa5"
    assert stuff(b"\x0f") == b"\x81\x5a"
    assert stuff(b"\x81") == b"\x81\xd4"
    assert stuff(b"\x01\xf0\x02\x0f\x03\x81\x04") == b"\x01\x81\xa5\x02\x81\x5a\x03\x81\xd4\x04"
    assert stuff(b"\x00\x55\xa5\x5a\xd4\xff") == b"\x00\x55\xa5\x5a\xd4\xff"  # nothing to do


@given(st.binary(max_size=200))
@FAST
def test_unstuff_inverts_stuff(data):
    stuffed = stuff(data)
    assert not ({0xF0, 0x0F} & set(stuffed))
    assert unstuff(stuffed) == data


@pytest.mark.parametrize("bad", [b"\x01\x81", b"\x81\x00", b"\x81\x81", b"\x02\x0f\x03"])
def test_unstuff_rejects_invalid_escapes(bad):
    with pytest.raises(FieldError):
        unstuff(bad)


# ---------------------------------------------------------------------------------------------
# Hand-derived frames


def test_ll_init_frame_by_hand():
    # Ll_init, packet number 1, high voltage level 6 (150 V):
    #   number+command = 1 << 10 | 0 = 0x0400 -> 04 00;  data = 6 << 1 = 0x0C
    #   body 04 00 0C has no byte to stuff -> 3 B on the wire
    #   length = start 1 + length 4 + checksum 4 + body 3 + stop 1 = 13 = 0x000D
    #            always stuffed: 81 (00^55=55) 81 (0D^55=58)
    #   CRC-16/XMODEM over 04 00 0C, register after each byte (crc ^= b<<8, 8 shifts, ^0x1021
    #   whenever bit 15 falls out):
    #     04: 0400 0800 1000 2000 4000 8000 1021 2042 4084        -> 0x4084
    #     00: 4084 8108 1231 2462 48C4 9188 3331 6662 CCC4        -> 0xCCC4
    #     0C: C0C4 91A9 3373 66E6 CDCC 8BB9 0753 0EA6 1D4C        -> 0x1D4C
    #   checksum always stuffed: 81 (1D^55=48) 81 (4C^55=19)
    expected = bytes.fromhex("F0 8155 8158 8148 8119 04 00 0C 0F")
    assert encode(LlInit(HighVoltage.V150, number=1)) == expected
    assert crc_bitwise(b"\x04\x00\x0c") == 0x1D4C
    assert decode(expected) == LlInit(HighVoltage.V150, number=1)


def test_channel_config_frame_by_hand():
    # Ll_channel_config, number 5, channel 1 (blue), execute, biphasic 240 us / 20 mA / gap 100 us
    #   number+command = 5 << 10 | 2 = 0x1402 -> 14 02
    #   byte 0 = execute 0x80 | channel 1 << 5 = 0x20 | (3 points - 1) = 0x02 -> A2
    #   point words = duration << 20 | (2*mA + 300) << 10 | 0 (reserved):
    #     (240 us, +20 mA): 0x0F0 << 20 | 340=0x154 << 10 = 0x0F000000 | 0x00055000 = 0F 05 50 00
    #     (100 us,   0 mA): 0x064 << 20 | 300=0x12C << 10 = 0x06400000 | 0x0004B000 = 06 44 B0 00
    #     (240 us, -20 mA): 0x0F0 << 20 | 260=0x104 << 10 = 0x0F000000 | 0x00041000 = 0F 04 10 00
    #   unstuffed: 14 02 A2 0F 05 50 00 06 44 B0 00 0F 04 10 00 (15 B)
    #   the two 0x0F become 81 5A (0F^55) -> stuffed body of 17 B:
    #     14 02 A2 81 5A 05 50 00 06 44 B0 00 81 5A 04 10 00
    #   length = 1 + 4 + 4 + 17 + 1 = 27 = 0x001B -> 81 55 81 4E (1B^55)
    #   CRC over the 17 stuffed bytes, register after each byte:
    #     14:52B5 02:EFF5 A2:6C69 81:4583 5A:60DE 05:E203 50:8499 00:480C 06:A50A
    #     44:E70F B0:2512 00:66C7 81:4AC9 5A:DB31 04:0B92 10:315A 00:7C72 -> 0x7C72
    #   checksum -> 81 29 (7C^55) 81 27 (72^55)
    expected = bytes.fromhex(
        "F0 8155 814E 8129 8127 14 02 A2 81 5A 05 50 00 06 44 B0 00 81 5A 04 10 00 0F"
    )
    packet = LlChannelConfig(1, biphasic_pulse(240, 20.0), execute=True, number=5)
    assert encode(packet) == expected
    assert crc_bitwise(bytes.fromhex("1402A2815A0550000644B000815A041000")) == 0x7C72
    assert decode(expected) == packet


def test_point_word_bit_order():
    assert Point(4095, 150.0).word() == 0xFFF << 20 | 600 << 10
    assert Point(0, -150.0).word() == 0
    assert Point(1, 0.0).word() == 0x0014B000
    assert Point(100, 0.5).word() == 100 << 20 | 301 << 10
    assert Point.from_word(100 << 20 | 301 << 10) == Point(100, 0.5)


def test_number_and_command_word():
    frame = encode_frame(63, Command.LL_CHANNEL_CONFIG_ACK, b"\x00\x00")
    assert decode_frame(frame) == Frame(63, 3, b"\x00\x00")
    assert frame[9:11] == b"\xfc\x03"  # 63 << 10 | 3, big-endian
    with pytest.raises(FieldError):
        encode_frame(64, 0)
    with pytest.raises(FieldError):
        LlInit(number=64)


# ---------------------------------------------------------------------------------------------
# Round trips

numbers = st.integers(0, 63)
results = st.integers(0, 255)
points = st.builds(Point, st.integers(0, 4095), st.integers(-300, 300).map(lambda c: c / 2))
ascii_text = st.text(st.characters(min_codepoint=0, max_codepoint=127), max_size=64)
byte = st.integers(0, 255)

packets = st.one_of(
    st.builds(LlInit, st.sampled_from(list(HighVoltage)), numbers),
    st.builds(sm3.LlInitAck, results, numbers),
    st.builds(
        LlChannelConfig,
        st.integers(0, 3),
        st.lists(points, min_size=1, max_size=16).map(tuple),
        st.booleans(),
        numbers,
    ),
    st.builds(sm3.LlChannelConfigAck, results, st.integers(0, 3), numbers),
    st.builds(sm3.LlStop, numbers),
    st.builds(sm3.LlStopAck, results, numbers),
    st.builds(sm3.GetVersion, numbers),
    st.builds(sm3.GetVersionAck, results, byte, byte, byte, numbers),
    st.builds(sm3.GetDeviceId, numbers),
    st.builds(sm3.GetDeviceIdAck, results, ascii_text, numbers),
    st.builds(sm3.GetBattery, numbers),
    st.builds(sm3.GetBatteryAck, results, st.integers(0, 100), numbers),
    st.builds(sm3.Reset, numbers),
    st.builds(sm3.GetStimulationStatus, numbers),
    st.builds(
        sm3.GetStimulationStatusAck,
        results,
        st.sampled_from(list(sm3.StimulationState)),
        st.sampled_from(list(HighVoltage)),
        numbers,
    ),
    st.builds(sm3.GeneralError, results, numbers),
    st.builds(sm3.UnknownCommand, results, st.integers(0, 1023), numbers),
)


def test_every_command_has_a_packet_type():
    assert set(sm3.PACKET_TYPES) == set(Command)
    assert all(cmd == cls.COMMAND for cmd, cls in sm3.PACKET_TYPES.items())


@given(packets)
@FAST
def test_packet_round_trip(packet):
    frame = encode(packet)
    assert frame[0] == 0xF0 and frame[-1] == 0x0F
    assert 0xF0 not in frame[9:-1] and 0x0F not in frame[9:-1]
    assert ((frame[2] ^ 0x55) << 8 | (frame[4] ^ 0x55)) == len(frame)  # on-wire length
    assert decode(frame) == packet


@given(numbers, st.integers(0, 1023), st.binary(max_size=400))
@FAST
def test_raw_frame_round_trip_with_arbitrary_data(number, command, data):
    frame = encode_frame(number, command, data)
    body = frame[9:-1]
    assert unstuff(body) == ((number << 10) | command).to_bytes(2, "big") + data
    assert crc16_xmodem(body) == ((frame[6] ^ 0x55) << 8 | (frame[8] ^ 0x55))
    assert decode_frame(frame) == Frame(number, command, data)
    assert StreamDecoder().feed_frames(frame) == [Frame(number, command, data)]


@given(st.lists(packets, min_size=1, max_size=8), st.data())
@FAST
def test_stream_round_trip_in_arbitrary_chunks(sequence, data):
    stream = b"".join(encode(p) for p in sequence)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=10)))
    decoder, out, last = StreamDecoder(), [], 0
    for cut in [*cuts, len(stream)]:
        out += decoder.feed(stream[last:cut])
        last = cut
    assert out == sequence
    assert decoder.buffered_bytes == 0


def test_always_stuffed_fields_may_carry_raw_special_bytes():
    # length 165 = 0x00A5 -> wire 81 55 81 F0: a raw start byte inside the length field
    frame = encode_frame(0, 2, bytes(153))
    assert frame[1:5] == b"\x81\x55\x81\xf0"
    # find data whose checksum high byte is 0x5A -> wire 81 0F: a raw stop byte in the checksum
    data = next(bytes([i, j]) for i in range(256) for j in range(256)
                if crc16_xmodem(stuff(b"\x00\x35" + bytes([i, j]))) >> 8 == 0x5A)  # fmt: skip
    frame2 = encode_frame(0, 53, data)
    assert frame2[5:7] == b"\x81\x0f"
    decoder = StreamDecoder()
    assert decoder.feed_frames(frame + frame2) == [Frame(0, 2, bytes(153)), Frame(0, 53, data)]


# ---------------------------------------------------------------------------------------------
# Malformed frames

GOOD = sm3.LlStopAck(Result.OK, number=9)


def _with_fields(body: bytes, length_delta: int = 0, crc_xor: int = 0) -> bytes:
    """A frame around an already stuffed body, with optionally wrong length or checksum."""
    length = 10 + len(body) + length_delta
    crc = crc16_xmodem(body) ^ crc_xor
    return b"\xf0" + sm3._stuff_always(length) + sm3._stuff_always(crc) + body + b"\x0f"


def _point_word_frame(word: int) -> bytes:
    return encode_frame(4, 2, b"\x80" + word.to_bytes(4, "big"))


MALFORMED = {
    "bad crc": (_with_fields(b"\x14\x02\x00\x00", crc_xor=0x0101), DecodeErrorKind.BAD_CRC),
    "bad length": (_with_fields(b"\x14\x05\x00", length_delta=2), DecodeErrorKind.BAD_LENGTH),
    "length not stuffed": (
        b"\xf0\x00\x0d\x81\x48\x81\x19\x04\x00\x0c\x0f",
        DecodeErrorKind.BAD_STUFFING,
    ),
    "bad escape": (_with_fields(b"\x14\x05\x81\x00"), DecodeErrorKind.BAD_STUFFING),
    "dangling escape": (_with_fields(b"\x14\x05\x00\x81"), DecodeErrorKind.BAD_STUFFING),
    "too short": (_with_fields(b"\x14"), DecodeErrorKind.BAD_LENGTH),
    "unknown command": (encode_frame(3, 999, b"\x01"), DecodeErrorKind.UNKNOWN_COMMAND),
    "init without data": (encode_frame(3, 0, b""), DecodeErrorKind.WRONG_SIZE),
    "config size": (encode_frame(3, 2, b"\x81\x00\x00\x00\x00"), DecodeErrorKind.WRONG_SIZE),
    "ack size": (encode_frame(3, 3, b"\x00"), DecodeErrorKind.WRONG_SIZE),
    "current code 601": (_point_word_frame(100 << 20 | 601 << 10), DecodeErrorKind.BAD_FIELD),
    "reserved bits": (_point_word_frame(100 << 20 | 300 << 10 | 1), DecodeErrorKind.BAD_FIELD),
    "voltage level 7": (encode_frame(3, 0, b"\x0e"), DecodeErrorKind.BAD_FIELD),
    "truncated": (encode(LlInit(number=2))[:-4], DecodeErrorKind.TRUNCATED),
    "oversize": (b"\xf0" + b"\x81\x00" * 4 + bytes(1300), DecodeErrorKind.OVERSIZE),
    "oversize framed": (_with_fields(bytes(1200)), DecodeErrorKind.OVERSIZE),
}


@pytest.mark.parametrize("name", list(MALFORMED))
def test_malformed_frame_is_rejected_and_decoder_recovers(name):
    bad, kind = MALFORMED[name]
    decoder = StreamDecoder()
    out = decoder.feed(bad + encode(GOOD))
    assert len(out) == 2, out
    assert isinstance(out[0], DecodeError) and out[0].kind is kind, out[0]
    assert out[1] == GOOD
    assert str(out[0]).startswith(kind.value)
    assert decoder.feed(encode(GOOD)) == [GOOD]


def test_errors_carry_the_header_when_readable():
    bad_crc = MALFORMED["bad crc"][0]
    (error,) = StreamDecoder().feed(bad_crc)
    assert (error.number, error.command) == (5, 2)
    (error,) = StreamDecoder().feed(encode_frame(3, 999))
    assert (error.number, error.command) == (3, 999)


def test_encoder_refuses_what_the_wire_cannot_carry():
    for bad in (lambda: Point(4096, 0.0), lambda: Point(10, 0.3), lambda: Point(10, 150.5),
                lambda: Point(-1, 0.0), lambda: LlChannelConfig(4, (Point(1, 1.0),)),
                lambda: LlChannelConfig(0, ()), lambda: LlChannelConfig(0, (Point(1, 1.0),) * 17),
                lambda: LlInit(7), lambda: sm3.GetBatteryAck(0, 101),
                lambda: sm3.GetDeviceIdAck(0, "x" * 65)):  # fmt: skip
        with pytest.raises(ValueError):
            bad()


# ---------------------------------------------------------------------------------------------
# Resynchronisation


def test_garbage_prefix_resync():
    good = encode(GOOD)
    out = StreamDecoder().feed(b"\x00\x13\x37\x0f\x81\x55" + good)
    assert [type(x) for x in out] == [DecodeError, sm3.LlStopAck]
    assert out[0].kind is DecodeErrorKind.GARBAGE and "6 B" in out[0].detail


def test_false_start_swallowing_the_real_header_is_recovered():
    # "F0 81" then a real frame: the fake start's escapes line up with the real frame's
    out = StreamDecoder().feed(b"\xf0\x81" + encode(GOOD))
    assert out[-1] == GOOD
    assert all(isinstance(x, DecodeError) for x in out[:-1])


def test_fake_header_hiding_a_frame_with_a_raw_start_in_its_checksum():
    # GOOD's checksum high byte is 0xA5, so its wire frame has a raw 0xF0 at position 6; a fake
    # start "F0 81 81 81" whose escapes line up with GOOD's must not make us resync on that one
    assert encode(GOOD)[6] == 0xF0
    out = StreamDecoder().feed(b"\xf0\x81\x81\x81" + encode(GOOD))
    assert out[-1] == GOOD
    assert all(isinstance(x, DecodeError) for x in out[:-1])


framing_like = st.lists(
    st.one_of(st.sampled_from([0xF0, 0x0F, 0x81, 0x00, 0xA5, 0x5A, 0xD4, 0x55]), byte),
    max_size=40,
).map(bytes)


@given(framing_like, packets, framing_like, packets, st.lists(st.integers(1, 40), max_size=20))
@FAST
def test_framing_like_garbage_around_good_frames_in_chunks(garbage, first, middle, second, sizes):
    stream = garbage + encode(first) + middle + encode(second)
    decoder, out, pos = StreamDecoder(), [], 0
    for size in [*sizes, len(stream)]:
        out += decoder.feed(stream[pos : pos + size])
        pos += size
    assert [x for x in out if not isinstance(x, DecodeError)] == [first, second]


@given(st.binary(max_size=300), packets, packets)
@FAST
def test_any_garbage_then_good_frames(garbage, first, second):
    out = StreamDecoder().feed(garbage + encode(first) + encode(second))
    assert [x for x in out if not isinstance(x, DecodeError)] == [first, second]


@given(st.lists(st.binary(max_size=200), max_size=10))
@FAST
def test_feed_never_raises_and_buffer_stays_bounded(chunks):
    decoder = StreamDecoder()
    for chunk in chunks:
        for item in decoder.feed(chunk):
            assert isinstance(item, (sm3.Packet, DecodeError))
        assert decoder.buffered_bytes <= sm3.MAX_FRAME_BYTES
    assert decoder.feed(encode(GOOD))[-1] == GOOD


# ---------------------------------------------------------------------------------------------
# Pulses and answers


def test_biphasic_pulse_is_charge_balanced_and_checked():
    pulse = biphasic_pulse(300, 25.0, gap_us=50)
    assert pulse == (Point(300, 25.0), Point(50, 0.0), Point(300, -25.0))
    assert sum(p.duration_us * p.current_ma for p in pulse) == 0
    assert biphasic_pulse(4095, -130.0)[0] == Point(4095, -130.0)
    for width, current in ((0, 25.0), (4096, 25.0), (300, 130.5), (300, 0.0), (300.0, 25.0)):
        with pytest.raises(ValueError):
            biphasic_pulse(width, current)


def test_error_answer_uses_the_commands_ack_or_general_error():
    assert sm3.error_answer(2, 7, Result.TRANSFER_ERROR) == sm3.LlChannelConfigAck(1, 0, 7)
    assert sm3.error_answer(0, 3, 2) == sm3.LlInitAck(2, number=3)
    assert sm3.error_answer(None, None, 1) == sm3.GeneralError(1, number=0)
    assert sm3.error_answer(58, 4, 2) == sm3.GeneralError(2, number=4)


def test_unknown_result_codes_are_kept():
    ack = decode(encode_frame(1, 3, b"\x03\x00"))
    assert ack == sm3.LlChannelConfigAck(3, 0, number=1)
    assert not isinstance(ack.result, Result)
    assert decode(encode_frame(1, 3, b"\x0a\x02")).result is Result.ELECTRODE_ERROR
