"""NDI Combined API subset: CRC, command framing, text and binary replies."""

import math
import struct

import pytest
from hypothesis import given, settings, strategies as st

from softarm.rig.protocols import ndi


# -- CRC ---------------------------------------------------------------------

def test_crc16_matches_the_values_ndicapi_hard_codes():
    # ndicapi's probe sends the literal "INIT:E3A5\r" and expects "OKAYA896\r"
    # and "RESETBE6F\r" (strings in the ndicapy binary; TOOLCHAIN.md).
    assert ndi.crc16(b"INIT:") == 0xE3A5
    assert ndi.crc16(b"OKAY") == 0xA896
    assert ndi.crc16(b"RESET") == 0xBE6F
    # ...and "VER:065EE\r", "GETINFO:Features.Firmware.Version0492\r" (seen on the wire).
    assert ndi.crc16(b"VER:0") == 0x65EE
    assert ndi.crc16(b"GETINFO:Features.Firmware.Version") == 0x0492


def test_crc16_is_crc16_arc():
    # Catalogue check value of CRC-16/ARC (reveng CRC catalogue): "123456789" -> 0xBB3D.
    assert ndi.crc16(b"123456789") == 0xBB3D
    # Running CRC over two pieces equals the CRC of the whole.
    assert ndi.crc16(b"6789", ndi.crc16(b"12345")) == 0xBB3D


# -- commands ----------------------------------------------------------------

def test_command_framing_colon_and_space_forms():
    assert ndi.encode_command("INIT") == b"INIT:E3A5\r"
    assert ndi.encode_command("BX", "0801", with_crc=False) == b"BX 0801\r"
    assert ndi.parse_command(b"INIT:E3A5") == ndi.Command("INIT", "", True)
    assert ndi.parse_command(b"BX 0801") == ndi.Command("BX", "0801", False)
    framed = ndi.encode_command("PENA", "0AD")
    assert ndi.parse_command(framed[:-1]) == ndi.Command("PENA", "0AD", True)


def test_comm_arguments_match_ndicapi():
    # scikit-surgerynditracker sends f"COMM:{NDI_115200}{NDI_8N1:03d}{NDI_NOHANDSHAKE}" = "COMM:50000".
    assert ndi.comm_args(115200) == "50000"
    assert ndi.comm_args(9600) == "00000"
    assert ndi.parse_comm_args("50000") == 115200
    with pytest.raises(ValueError, match="cannot set 12345 baud"):
        ndi.comm_args(12345)
    with pytest.raises(ndi.NdiDeviceError) as err:
        ndi.parse_comm_args("51000")  # 7 data bits: not supported by this subset
    assert err.value.code == 0x06


@pytest.mark.parametrize("line, code", [
    (b"INIT:E3A6", 0x04),       # wrong CRC
    (b"INIT:", 0x04),           # colon form without CRC
    (b"INIT:ZZZZ", 0x04),       # non-hex CRC
    (b"init:E3A5", 0x01),       # lower case is not a command
    (b"INIT", 0x01),            # no separator
    (b"", 0x01),
])
def test_bad_commands_give_the_device_error_code(line, code):
    with pytest.raises(ndi.NdiDeviceError) as err:
        ndi.parse_command(line)
    assert err.value.code == code


def test_encode_command_rejects_bad_input():
    with pytest.raises(ValueError):
        ndi.encode_command("init")
    with pytest.raises(ValueError):
        ndi.encode_command("TX", "08\r01")


# -- text replies --------------------------------------------------------------

def test_text_replies():
    assert ndi.OKAY == b"OKAYA896\r"
    assert ndi.RESET == b"RESETBE6F\r"
    assert ndi.decode_reply(b"OKAYA896\r") == "OKAY"
    with pytest.raises(ndi.NdiDeviceError) as err:
        ndi.decode_reply(ndi.encode_error(0x0C), "TX")
    assert err.value.code == 0x0C and "TX" in str(err.value) and "current mode" in str(err.value)
    with pytest.raises(ndi.NdiProtocolError, match="bad CRC"):
        ndi.decode_reply(b"OKAYA897\r")
    with pytest.raises(ndi.NdiProtocolError, match="not terminated"):
        ndi.decode_reply(b"OKAYA896")


def test_split_reply_handles_text_binary_and_partial_input():
    bx = ndi.encode_bx([])
    assert ndi.split_reply(ndi.OKAY + b"RES") == (ndi.OKAY, b"RES")
    assert ndi.split_reply(b"OKAY") == (None, b"OKAY")
    assert ndi.split_reply(bx + ndi.OKAY) == (bx, ndi.OKAY)
    assert ndi.split_reply(bx[:-1]) == (None, bx[:-1])
    assert ndi.split_reply(bx[:3]) == (None, bx[:3])
    bad_header = bytearray(bx)
    bad_header[2] ^= 0x10  # the length: must not be trusted
    with pytest.raises(ndi.NdiProtocolError, match="header CRC"):
        ndi.split_reply(bytes(bad_header))


def test_phsr_codec():
    entries = [ndi.HandleState(0x0A, 0x001), ndi.HandleState(0x0B, 0x031)]
    assert ndi.encode_phsr(entries) == "020A0010B031"
    assert ndi.decode_phsr("020A0010B031") == entries
    assert ndi.decode_phsr("00") == []
    with pytest.raises(ndi.NdiProtocolError):
        ndi.decode_phsr("020A001")


# -- transforms ----------------------------------------------------------------

def _example():
    return [
        ndi.ToolTransform(0x0A, ndi.HANDLE_VALID, (0.9, 0.1, -0.2, 0.3), (1.5, -200.25, 33.0), 0.1234,
                          0x31, 1234),
        ndi.missing_transform(0x0B, 0x31, 1235),
    ]


def test_tx_reply_layout_follows_the_api_guide():
    # Hand-written from the NDI TX layout: count, handle, 4 x (sign + 5 digits, 1e-4),
    # 3 x (sign + 6 digits, 1e-2 mm), error (sign + 5 digits, 1e-4), status (8 hex),
    # frame (8 hex), LF; "MISSING" replaces the transform; system status (4 hex); CRC.
    text = ndi.decode_reply(ndi.encode_tx(_example()))
    assert text == ("020A+09000+01000-02000+03000+000150-020025+003300+01234"
                    "00000031000004D2\n0BMISSING00000031000004D3\n0000")


def test_bx_reply_layout():
    raw = ndi.encode_bx(_example())
    # Header: C4 A5, body length, CRC of those four bytes.
    length, header_crc = struct.unpack_from("<HH", raw, 2)
    assert raw[:2] == b"\xc4\xa5" and header_crc == ndi.crc16(raw[:4])
    # Body: count, then per handle: handle, status, [8 floats], port status, frame; system status.
    assert length == 1 + (2 + 32 + 8) + (2 + 8) + 2
    assert len(raw) == 6 + length + 2
    assert raw[6] == 2 and raw[7] == 0x0A and raw[8] == ndi.HANDLE_VALID


def test_transform_round_trips():
    transforms, system = ndi.decode_tx(ndi.decode_reply(ndi.encode_tx(_example(), 0x00AB)))
    assert system == 0x00AB
    assert transforms[0][:2] == (0x0A, ndi.HANDLE_VALID) and transforms[0].frame == 1234
    assert transforms[0].quaternion == pytest.approx((0.9, 0.1, -0.2, 0.3), abs=1e-12)
    assert transforms[1].status == ndi.HANDLE_MISSING and math.isnan(transforms[1].quaternion[0])
    transforms, _ = ndi.decode_bx(ndi.encode_bx(_example()))
    # float32 on the wire: relative 6e-8.
    assert transforms[0].position == pytest.approx((1.5, -200.25, 33.0), rel=1e-7)
    assert transforms[1].port_status == 0x31 and transforms[1].frame == 1235


unit = st.floats(-1.0, 1.0, allow_nan=False)
transform_strategy = st.builds(
    ndi.ToolTransform,
    handle=st.integers(1, 0xFF),
    status=st.just(ndi.HANDLE_VALID),
    quaternion=st.tuples(unit, unit, unit, unit),
    position=st.tuples(*[st.floats(-9999.0, 9999.0, allow_nan=False)] * 3),
    error=st.floats(0.0, 9.0, allow_nan=False),
    port_status=st.integers(0, 0xFFFFFFFF),
    frame=st.integers(0, 0xFFFFFFFF),
)
entries = st.lists(st.one_of(
    transform_strategy,
    st.builds(ndi.missing_transform, st.integers(1, 0xFF), st.integers(0, 0xFFFFFFFF), st.integers(0, 0xFFFFFFFF)),
), max_size=4)


@settings(max_examples=150, deadline=None)
@given(entries, st.integers(0, 0xFFFF))
def test_tx_round_trip_to_its_resolution(items, system):
    decoded, system_back = ndi.decode_tx(ndi.decode_reply(ndi.encode_tx(items, system)))
    assert system_back == system and len(decoded) == len(items)
    for a, b in zip(items, decoded):
        assert (a.handle, a.status, a.port_status, a.frame) == (b.handle, b.status, b.port_status, b.frame)
        if a.status == ndi.HANDLE_VALID:
            # TX resolution: 1e-4 for quaternion and error, 0.01 mm for position (half an LSB).
            assert b.quaternion == pytest.approx(a.quaternion, abs=0.5e-4 + 1e-12)
            assert b.position == pytest.approx(a.position, abs=0.5e-2 + 1e-9)
            assert b.error == pytest.approx(a.error, abs=0.5e-4 + 1e-12)


@settings(max_examples=150, deadline=None)
@given(entries, st.integers(0, 0xFFFF))
def test_bx_round_trip_to_float32(items, system):
    decoded, system_back = ndi.decode_bx(ndi.encode_bx(items, system))
    assert system_back == system and len(decoded) == len(items)
    for a, b in zip(items, decoded):
        assert (a.handle, a.status, a.port_status, a.frame) == (b.handle, b.status, b.port_status, b.frame)
        if a.status == ndi.HANDLE_VALID:
            expected = struct.unpack("<8f", struct.pack("<8f", *a.quaternion, *a.position, a.error))
            assert (*b.quaternion, *b.position, b.error) == expected


def _decode_text(raw):
    text = ndi.decode_reply(raw)
    return ndi.decode_tx(text)


def _decode_binary(raw):
    reply, rest = ndi.split_reply(raw)
    if reply is None or rest:
        raise ndi.NdiProtocolError("incomplete or too long")
    return ndi.decode_bx(reply)


@pytest.mark.parametrize("encode, decode", [(ndi.encode_tx, _decode_text), (ndi.encode_bx, _decode_binary)])
def test_every_single_byte_corruption_is_rejected(encode, decode):
    # CRC-16 detects every error burst of up to 16 bits, so every change of one byte
    # (position x value, exhaustively) must be rejected, header and CR included.
    raw = encode(_example())
    decode(raw)
    for position in range(len(raw)):
        for mask in range(1, 256):
            corrupted = bytearray(raw)
            corrupted[position] ^= mask
            with pytest.raises(ndi.NdiProtocolError):
                decode(bytes(corrupted))
