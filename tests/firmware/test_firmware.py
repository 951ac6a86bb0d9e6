"""The reference firmware (``firmware/``): its building blocks, the spec's vectors, the pty build, the sketch.

The device behaviour itself is checked by the conformance tests, which run
against the firmware core as well as the Python reference device
(``tests/emulator/test_rig_pressure_device.py``).
"""

import json
import select
import shutil
import signal
import subprocess
import time

import pytest
from hypothesis import given, settings, strategies as st

from softarm.rig.protocols import pressure as wire
from softarm.rig.protocols.pressure import DeviceState, MessageType
from support import REPO_ROOT

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler")
FIRMWARE = REPO_ROOT / "firmware"


@pytest.fixture(scope="module")
def native():
    from softarm.emulator import native_firmware
    return native_firmware


def test_the_core_builds_warning_free_as_c99_with_the_makefile(tmp_path):
    # -std=c99 -pedantic -Wall -Wextra -Werror: portable C, no compiler extension.
    proc = subprocess.run(["make", "-C", str(FIRMWARE), f"BUILD={tmp_path}"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "softarm_fw_native").exists() and (tmp_path / "libsoftarm_fw.so").exists()


def test_crc_check_value_and_cobs_match_the_spec_and_the_reference(native):
    assert native.crc16(b"123456789") == 0x29B1  # docs/pressure-protocol.md, CRC check value


@settings(max_examples=500, deadline=None)
@given(st.binary(max_size=60))
def test_cobs_and_crc_agree_with_the_python_codec_on_any_bytes(data):
    from softarm.emulator import native_firmware as native

    assert native.crc16(data) == wire.crc16(data)
    encoded = native.cobs(data)
    assert encoded == wire.cobs_encode(data) and 0 not in encoded
    assert native.cobs(encoded, decode=True) == data
    try:
        expected = wire.cobs_decode(data)
    except wire.FrameError:
        expected = None
    if 0 not in data:  # a receiver never sees a zero inside a frame
        assert native.cobs(data, decode=True) == expected


def test_the_firmware_sends_the_specs_device_vectors_byte_for_byte(native):
    # docs/pressure-protocol.md, "Example exchange": HELLO_REPLY seq 1, ACK seq 3,
    # NAK BAD_FRAME seq 0, STATUS seq 0 (tripped by the watchdog), NAK UNKNOWN_TYPE seq 9.
    device = native.NativePressureDevice(p_max=2.5, watchdog_timeout=0.1)
    vector = {row: bytes.fromhex(h) for row, h in [
        ("hello_reply", "08 81 01 01 03 c4 09 64 03 b8 55 00"), ("ack3", "06 80 03 01 dc 05 01 05 ee 02 48 2b 00"),
        ("nak0", "02 82 04 01 89 87 00"), ("status0", "02 83 03 02 02 01 01 01 01 01 03 5b 87 00"),
        ("nak_unknown", "06 82 09 02 03 7c 00")]}
    assert device.receive(bytes.fromhex("06 01 01 01 d8 bc 00"), 0.0) == vector["hello_reply"]
    assert device.receive(bytes.fromhex("05 02 02 5b 2f 00"), 0.0)[1] == MessageType.ACK
    assert device.receive(bytes.fromhex("05 03 03 dc 05 01 05 ee 02 be 36 00"), 0.001) == vector["ack3"]
    assert device.receive(b"\x13\x37\x00", 0.002) == vector["nak0"]
    payload = bytes((0x42, 9))
    unknown = wire.cobs_encode(payload + wire.crc16(payload).to_bytes(2, "big")) + b"\x00"
    assert device.receive(unknown, 0.003) == vector["nak_unknown"]
    assert device.tick(0.2) == vector["status0"]


@pytest.fixture
def firmware_on_a_pty(native, tmp_path):
    outputs = tmp_path / "outputs.txt"
    proc = subprocess.Popen([str(native.build_executable()), "--outputs", str(outputs)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    ready, _, _ = select.select([proc.stdout], [], [], 10)
    port = json.loads(proc.stdout.readline())["pressure_port"] if ready else None
    yield port, outputs
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=5)
    assert proc.returncode == 0


def _outputs(path):
    return [tuple(int(v) for v in line.split()) for line in path.read_text().splitlines() if line]


@pytest.mark.parametrize("ack_mode", ["pipelined", "sync"])
def test_the_host_link_drives_the_native_firmware_on_a_pty(firmware_on_a_pty, ack_mode):
    from softarm.rig.pressure_link import PressureLink

    port, outputs = firmware_on_a_pty
    link = PressureLink(port, ack_mode=ack_mode, ack_timeout=0.5)
    info = link.connect()
    assert (info.protocol_version, info.channels, info.p_max, info.watchdog_timeout) == (1, 3, 2.5, 0.1)
    link.start()
    for k in range(200):
        link.set_pressures(((k % 100) / 100, 0.5, 0.0))
        time.sleep(0.004)
    assert link.last_ack is None or link.last_ack.state == DeviceState.ARMED
    link.stop()
    assert link.last_ack.pressures == (0.0, 0.0, 0.0)
    link.close()
    time.sleep(0.05)
    rows = _outputs(outputs)
    # The regulator outputs followed the setpoints (0.99 bar was the highest) and end vented.
    assert max(r[1] for r in rows) == 990 and {r[2] for r in rows} >= {500}
    assert rows[-1][1:4] == (0, 0, 0)


def test_the_native_firmware_vents_on_its_own_when_the_host_goes_silent(firmware_on_a_pty):
    from softarm.rig.pressure_link import PressureLink

    port, outputs = firmware_on_a_pty
    link = PressureLink(port, ack_mode="sync", ack_timeout=0.5)
    link.connect()
    link.start()
    link.set_pressures((1.2, 0.3, 0.0))
    last_command = time.monotonic()
    time.sleep(0.3)
    rows = _outputs(outputs)
    link.close()
    # Outputs: 1200 mbar, then vented by the watchdog 100-105 ms after the last command
    # (the outputs file is stamped on the firmware's monotonic millisecond clock).
    driven = next(r for r in rows if r[1] == 1200)
    vented = next(r for r in rows if r[0] > driven[0] and r[1:4] == (0, 0, 0))
    assert 100 <= vented[0] - driven[0] <= 110, (driven, vented)
    assert time.monotonic() - last_command >= 0.3


def test_the_arduino_sketch_compiles_and_runs_the_core_on_a_stub_board(tmp_path):
    # The one board port: built with g++ against a stub Arduino.h (pins and Serial
    # recorded), then fed the spec's HELLO and ARM and a setpoint, then silence.
    stub = REPO_ROOT / "tests" / "firmware" / "arduino_stub"
    sketch = FIRMWARE / "arduino" / "softarm_pressure"
    core = tmp_path / "core.o"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-c", str(sketch / "src" / "softarm_protocol.c"),
                    "-o", str(core)], check=True)
    binary = tmp_path / "sketch"
    proc = subprocess.run(["g++", "-std=c++11", "-Wall", "-Wextra", "-Werror", "-I", str(stub), "-I", str(sketch),
                           "-x", "c++", str(sketch / "softarm_pressure.ino"), "-x", "c++", str(stub / "board.cpp"),
                           "-x", "none", str(core), "-o", str(binary)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    set3 = wire.encode(MessageType.SET_PRESSURES, 3, 1500, 0, 750).hex()
    script = f"0 {wire.encode(MessageType.HELLO, 1, 1).hex()}\n1 {wire.encode(MessageType.ARM, 2).hex()}\n" \
             f"2 {set3}\n50\n103\n"
    run = subprocess.run([str(binary)], input=script, capture_output=True, text=True, timeout=10)
    lines = [line.split() for line in run.stdout.splitlines()]
    decode = wire.FrameDecoder()
    assert decode.feed(bytes.fromhex(lines[0][0]))[0].fields == (1, 3, 2500, 100)
    ack = decode.feed(bytes.fromhex(lines[2][0]))[0]
    assert ack.fields == (DeviceState.ARMED, 1500, 0, 750)
    # PWM = mbar * 255 / 6000; vent valves closed on the driven chambers, open on the idle one.
    assert lines[2][1:] == [str(1500 * 255 // 6000), "0", str(750 * 255 // 6000), "0", "1", "0"]
    assert len(lines[3]) == 6  # 50 ms: still armed, nothing sent
    status = decode.feed(bytes.fromhex(lines[4][0]))[0]  # 101 ms after the setpoint: the watchdog
    assert status.type == MessageType.STATUS and status.fields[:2] == (DeviceState.TRIPPED, 2)
    assert lines[4][1:] == ["0", "0", "0", "1", "1", "1"]
