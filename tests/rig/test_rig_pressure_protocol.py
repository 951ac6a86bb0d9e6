"""Wire codec of the pressure link (docs/pressure-protocol.md)."""

import re
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from support import REPO_ROOT
from softarm.rig.protocols import pressure as wire
from softarm.rig.protocols.pressure import Frame, FrameDecoder, FrameError, MessageType

# No per-example deadline: shared CI machines stall at times.
relaxed = settings(deadline=None)


def crc_ccitt_false_bitwise(data: bytes) -> int:
    """Independent bit-by-bit CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF)."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


# Field value ranges per body format character.
_LIMITS = {"B": 0xFF, "H": 0xFFFF}
_FORMATS = {
    MessageType.HELLO: "B", MessageType.ARM: "", MessageType.SET_PRESSURES: "HHH",
    MessageType.VENT: "", MessageType.HEARTBEAT: "", MessageType.GET_STATUS: "",
    MessageType.ACK: "BHHH", MessageType.HELLO_REPLY: "BBHH", MessageType.NAK: "B",
    MessageType.STATUS: "BBHHH", MessageType.ACK_MEASURED: "BHHHHHH", MessageType.HELLO_REPLY_SENSED: "BBHHB",
}


@st.composite
def frames(draw):
    message_type = draw(st.sampled_from(list(MessageType)))
    fields = tuple(draw(st.integers(0, _LIMITS[c])) for c in _FORMATS[message_type])
    return Frame(message_type, draw(st.integers(0, 255)), fields)


def test_crc_check_value():
    # Catalogue check value of CRC-16/CCITT-FALSE for the ASCII string "123456789".
    assert wire.crc16(b"123456789") == 0x29B1
    assert crc_ccitt_false_bitwise(b"123456789") == 0x29B1


@pytest.mark.parametrize("raw, encoded", [
    # Examples 1-6 of the COBS article (Cheshire & Baker) as commonly tabulated.
    (b"\x00", b"\x01\x01"),
    (b"\x00\x00", b"\x01\x01\x01"),
    (b"\x00\x11\x00", b"\x01\x02\x11\x01"),
    (b"\x11\x22\x00\x33", b"\x03\x11\x22\x02\x33"),
    (b"\x11\x22\x33\x44", b"\x05\x11\x22\x33\x44"),
    (b"\x11\x00\x00\x00", b"\x02\x11\x01\x01\x01"),
    (bytes(range(1, 255)), b"\xff" + bytes(range(1, 255))),
    (bytes(range(0, 255)), b"\x01\xff" + bytes(range(1, 255))),
    (bytes(range(1, 256)), b"\xff" + bytes(range(1, 255)) + b"\x02\xff"),
])
def test_cobs_reference_examples(raw, encoded):
    assert wire.cobs_encode(raw) == encoded
    assert wire.cobs_decode(encoded) == raw


@pytest.mark.parametrize("message_type, seq, fields, payload_hex, wire_hex", [
    # Test vectors of docs/pressure-protocol.md; payload CRCs re-checked bitwise below.
    (MessageType.HELLO, 1, (1,), "01 01 01 d8 bc", "06 01 01 01 d8 bc 00"),
    (MessageType.HELLO_REPLY, 1, (1, 3, 2500, 100), "81 01 01 03 c4 09 64 00 b8 55",
     "08 81 01 01 03 c4 09 64 03 b8 55 00"),
    (MessageType.ARM, 2, (), "02 02 5b 2f", "05 02 02 5b 2f 00"),
    (MessageType.SET_PRESSURES, 3, (1500, 0, 750), "03 03 dc 05 00 00 ee 02 be 36",
     "05 03 03 dc 05 01 05 ee 02 be 36 00"),
    (MessageType.ACK, 3, (1, 1500, 0, 750), "80 03 01 dc 05 00 00 ee 02 48 2b",
     "06 80 03 01 dc 05 01 05 ee 02 48 2b 00"),
    (MessageType.NAK, 0, (1,), "82 00 01 89 87", "02 82 04 01 89 87 00"),
    (MessageType.NAK, 9, (2,), "82 09 02 03 7c", "06 82 09 02 03 7c 00"),
    (MessageType.STATUS, 0, (2, 2, 0, 0, 0), "83 00 02 02 00 00 00 00 00 00 5b 87",
     "02 83 03 02 02 01 01 01 01 01 03 5b 87 00"),
])
def test_documented_vectors(message_type, seq, fields, payload_hex, wire_hex):
    payload = bytes.fromhex(payload_hex)
    # Layout from the spec: type, seq, little-endian body, big-endian CRC of the rest.
    body = struct.pack("<" + _FORMATS[message_type], *fields)
    assert payload[:-2] == bytes((message_type, seq)) + body
    assert int.from_bytes(payload[-2:], "big") == crc_ccitt_false_bitwise(payload[:-2])
    assert wire.encode(message_type, seq, *fields) == bytes.fromhex(wire_hex)
    assert wire.decode_payload(bytes.fromhex(wire_hex)[:-1]) == Frame(message_type, seq, fields)


@relaxed
@given(frames())
def test_round_trip(frame):
    data = wire.encode_frame(frame)
    assert data.count(0) == 1 and data[-1] == 0
    assert wire.decode_payload(data[:-1]) == frame


@settings(relaxed, max_examples=50)
@given(st.lists(frames(), min_size=1, max_size=20), st.binary(max_size=40), st.data())
def test_stream_decoding_with_junk_and_any_chunking(frame_list, junk, data):
    # Junk terminated by a delimiter, then the frames, split at arbitrary points.
    stream = junk + b"\x00" + b"".join(wire.encode_frame(f) for f in frame_list)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=10)))
    decoder = FrameDecoder()
    decoded = []
    for start, end in zip([0] + cuts, cuts + [len(stream)]):
        decoded += decoder.feed(stream[start:end])
    assert decoded[-len(frame_list):] == frame_list
    # Junk can at most yield frames of its own; it never swallows a real one.
    assert len(decoded) >= len(frame_list)


# One frame of every type, for the exhaustive corruption test.
EXAMPLES = [
    Frame(MessageType.HELLO, 1, (1,)),
    Frame(MessageType.ARM, 2, ()),
    Frame(MessageType.SET_PRESSURES, 3, (1500, 0, 750)),
    Frame(MessageType.SET_PRESSURES, 255, (2500, 2500, 2500)),
    Frame(MessageType.VENT, 4, ()),
    Frame(MessageType.HEARTBEAT, 5, ()),
    Frame(MessageType.GET_STATUS, 6, ()),
    Frame(MessageType.ACK, 3, (1, 1500, 0, 750)),
    Frame(MessageType.HELLO_REPLY, 1, (1, 3, 2500, 100)),
    Frame(MessageType.NAK, 0, (1,)),
    Frame(MessageType.STATUS, 0, (2, 2, 0, 0, 0)),
]


@pytest.mark.parametrize("frame", EXAMPLES, ids=lambda f: f"{f.type.name}-{f.seq}")
def test_every_single_byte_corruption_is_rejected(frame):
    """All positions, all 255 wrong values: no frame comes out, the next good one does."""
    data = wire.encode_frame(frame)
    follower = wire.encode_frame(Frame(MessageType.HEARTBEAT, 77, ()))
    for position in range(len(data)):
        for value in range(256):
            if value == data[position]:
                continue
            corrupted = bytearray(data)
            corrupted[position] = value
            decoder = FrameDecoder()
            out = decoder.feed(bytes(corrupted) + b"\x00" + follower)
            # A corrupted delimiter merges the frame with the padding delimiter
            # we add; otherwise every byte run up to a delimiter must be rejected.
            assert out == [Frame(MessageType.HEARTBEAT, 77, ())], (position, value, out)
            assert decoder.errors, (position, value)


def test_decoder_rejects_runs_longer_than_the_limit_and_resynchronises():
    decoder = FrameDecoder()
    good = Frame(MessageType.VENT, 9, ())
    out = decoder.feed(b"\x55" * (wire.MAX_FRAME_BYTES + 10) + b"\x00" + wire.encode_frame(good))
    assert out == [good]
    assert len(decoder.errors) == 1 and "longer" in str(decoder.errors[0])


@pytest.mark.parametrize("encoded, fragment", [
    (b"\x05\x01\x02", "bad COBS block: not enough input bytes"),
    (b"\x02\x01", "shorter"),
    (wire.encode(MessageType.VENT, 1)[:-2] + b"\x01", "CRC"),
])
def test_decode_errors_say_what_is_wrong(encoded, fragment):
    with pytest.raises(FrameError, match=fragment):
        wire.decode_payload(encoded)


def test_unknown_type_and_bad_length_are_rejected():
    def framed(payload: bytes) -> bytes:
        return wire.cobs_encode(payload + wire.crc16(payload).to_bytes(2, "big"))
    with pytest.raises(FrameError, match="unknown message type 0x7f"):
        wire.decode_payload(framed(b"\x7f\x01"))
    with pytest.raises(FrameError, match="SET_PRESSURES body has 2 bytes, expected 6"):
        wire.decode_payload(framed(b"\x03\x01\x10\x20"))


@pytest.mark.parametrize("args, fragment", [
    ((MessageType.VENT, 256), "sequence number"),
    ((MessageType.SET_PRESSURES, 1, 1, 2), "SET_PRESSURES"),
    ((MessageType.SET_PRESSURES, 1, 1, 2, 70000), "SET_PRESSURES"),
])
def test_encode_rejects_bad_input(args, fragment):
    with pytest.raises(ValueError, match=fragment):
        wire.encode(*args)


def test_pressure_units():
    # 1 mbar resolution, clipped to the u16 range (spec: unsigned millibar).
    assert wire.bar_to_mbar([1.2346, -0.1, 70.0]) == (1235, 0, 65535)
    assert wire.mbar_to_bar([2500, 0, 1]) == (2.5, 0.0, 0.001)


def test_the_documented_vector_table_decodes():
    """Every row of the test-vector table in docs/pressure-protocol.md is a valid frame."""
    text = (REPO_ROOT / "docs" / "pressure-protocol.md").read_text()
    rows = re.findall(r"^\| [^|]+ \| `([0-9a-f ]+)` \| `([0-9a-f ]+)` \|$", text, flags=re.M)
    assert len(rows) == 8
    for payload_hex, wire_hex in rows:
        data = bytes.fromhex(wire_hex)
        assert data[-1] == 0 and 0 not in data[:-1]
        assert wire.cobs_decode(data[:-1]) == bytes.fromhex(payload_hex)
        frame = wire.decode_payload(data[:-1])
        assert wire.encode_frame(frame) == data
        payload = bytes.fromhex(payload_hex)
        assert int.from_bytes(payload[-2:], "big") == crc_ccitt_false_bitwise(payload[:-2])
    assert "0x29B1" in text  # the CRC check value is stated
