"""Fuzz the host's two links: random and mutated byte streams from the emulated devices.

Each case runs the whole rig plant (``RigPlant``: pressure link, tracker
adapter, safety checks) in the real loop (``run_loop``, observer-based
controller on the sine of eq. 37) over pseudo-terminals, against the
reference device state machines whose replies are damaged by a seeded
:class:`support.rig_fuzz.Mutator` (one device at a time). The sensor does
not move while the reference rises, so the chambers are pressurised (about
0.15-0.25 bar within 2 s) while the stream is damaged.

Every case must end in one of two ways: the run completes, or a rig fault
stops it with the chambers vented (acknowledged, or VENT sent and the
device's own watchdog as back-up) -- never an unexpected exception, a native
crash, a hang, or a regulator setpoint outside [0, p_max]. The time per case
is ``SOFTARM_FUZZ_SECONDS`` (default 2 s of loop).
"""

import importlib.util
import os
import time

import pytest

from softarm.experiments.hil import build_controller, build_reference
from softarm.rig.config import load_config
from softarm.rig.plant import RigPlant
from softarm.rig.safety import RigFault
from softarm.simulation import loop
from support.rig_fuzz import FuzzPressureServer, FuzzTrackerServer, Mutator

SECONDS = float(os.environ.get("SOFTARM_FUZZ_SECONDS", "2"))
P_MAX = 2.0  # host limit (limits.p_max default); the device accepts up to 2.5 bar
HAS_NDICAPI = importlib.util.find_spec("ndicapy") is not None
OUTCOMES = []

# (name, damaged device, mode, rate, delay [s], tracker backend, tracker reply, ack mode)
CASES = [
    ("pressure-mutate-pipelined", "pressure", "mutate", 0.01, 0.0, "pyserial", "bx", "pipelined"),
    ("pressure-mutate-sync", "pressure", "mutate", 0.01, 0.0, "pyserial", "bx", "sync"),
    ("pressure-noise-pipelined", "pressure", "noise", 0.01, 0.5, "pyserial", "bx", "pipelined"),
    ("pressure-noise-sync", "pressure", "noise", 0.01, 0.5, "pyserial", "bx", "sync"),
    ("pressure-handshake-mutate", "pressure", "mutate", 0.3, 0.0, "pyserial", "bx", "pipelined"),
    ("tracker-mutate-pyserial-bx", "tracker", "mutate", 0.05, 0.0, "pyserial", "bx", "pipelined"),
    ("tracker-mutate-pyserial-tx", "tracker", "mutate", 0.05, 0.0, "pyserial", "tx", "sync"),
    ("tracker-noise-pyserial-bx", "tracker", "noise", 0.05, 0.5, "pyserial", "bx", "pipelined"),
    ("tracker-mutate-ndicapi-bx", "tracker", "mutate", 0.05, 0.0, "ndicapi", "bx", "pipelined"),
    ("tracker-noise-ndicapi-bx", "tracker", "noise", 0.05, 0.5, "ndicapi", "bx", "sync"),
    ("tracker-mutate-ndicapi-tx", "tracker", "mutate", 0.05, 0.5, "ndicapi", "tx", "pipelined"),
]


def _case_params():
    for case in CASES:
        marks = [pytest.mark.slow]
        if case[5] == "ndicapi" and not HAS_NDICAPI:
            marks.append(pytest.mark.skip(reason="ndicapi not installed"))
        yield pytest.param(case, id=case[0], marks=marks)


@pytest.mark.parametrize("case", list(_case_params()))
@pytest.mark.parametrize("seed", [1, 2])
def test_damaged_replies_end_in_a_clean_vented_fault_or_the_run_goes_on(case, seed):
    name, target, mode, rate, delay, backend, reply, ack_mode = case
    damage = Mutator(seed, rate, mode, delay)
    intact = Mutator(seed, 0.0)
    pressure = FuzzPressureServer(damage if target == "pressure" else intact).start()
    tracker = FuzzTrackerServer(damage if target == "tracker" else intact).start()
    try:
        config = load_config(None, {
            "ports.pressure_port": pressure.name, "ports.tracker_port": tracker.name,
            "ports.pressure_ack_mode": ack_mode, "tracker.backend": backend,
            "calibration.rest_pose_samples": 10,
            # In-process device threads share the interpreter with the loop (as the
            # emulated rig does not): the emulator's ACK tolerance.
            "limits.ack_timeout": 0.05 if ack_mode == "pipelined" else 0.008,
        })
        plant = RigPlant(config)
        if reply == "tx":
            plant.tracker.settings = plant.tracker.settings.__class__(
                **{**plant.tracker.settings.__dict__, "reply": "tx"})
        started = time.monotonic()
        result = loop.run_loop(plant, build_controller("observer", config), build_reference("sine"), SECONDS)
        wall = time.monotonic() - started
        # The device's own watchdog is the back-up when the VENT was not acknowledged.
        deadline = time.monotonic() + 0.3
        while not pressure.device.vented and time.monotonic() < deadline:
            time.sleep(0.005)
        vented = pressure.device.vented
    finally:
        pressure.close()
        tracker.close()
    fault = result.fault
    OUTCOMES.append((name, seed, result.stop_reason, getattr(fault, "kind", None),
                     getattr(fault, "vent_status", None), round(wall, 2), pressure.max_mbar, dict(damage.counts)))
    print(OUTCOMES[-1])
    # Never a hang: ndicapi's fixed 5 s read timeout is the longest wait there is.
    assert wall < SECONDS + 15.0, wall
    # Never outside [0, p_max]: host clamp 2.0 bar, whatever came back.
    assert 0 <= pressure.min_mbar and pressure.max_mbar <= P_MAX * 1000
    assert vented
    if result.stop_reason == loop.COMPLETED:
        assert result.stop_error is None
        return
    # Otherwise: a rig fault (never an unexpected exception), vented or never armed.
    assert result.stop_reason == loop.PLANT_ERROR and isinstance(fault, RigFault), (result.stop_reason, fault)
    assert fault.vent_status in ("vented", "unconfirmed", "not_needed"), fault.report()
    assert fault.kind in ("serial_error", "heartbeat_ack", "stale_frame", "port_vanished", "missing_frame",
                          "out_of_volume", "rest_pose", "non_finite", "angle_limit"), fault.kind


# -- the decoders alone, on arbitrary bytes (hypothesis; fast) -------------------------

from hypothesis import given, settings, strategies as st  # noqa: E402

from softarm.rig.protocols import ndi, pressure as wire  # noqa: E402


@settings(max_examples=2000, deadline=None)
@given(st.binary(max_size=300))
def test_the_ndi_decoders_raise_only_protocol_errors_on_any_bytes(data):
    # What the pyserial backend does with a reply: split it off the buffer, then decode
    # it as text (CRC checked), BX or TX. Any bytes: a reply, or NdiProtocolError,
    # NdiDeviceError (an ERRORxx) or ValueError -- nothing else (the backend maps these).
    expected = (ndi.NdiProtocolError, ndi.NdiDeviceError, ValueError)  # what the backend maps
    try:
        reply, rest = ndi.split_reply(data)
    except expected:
        return
    assert reply is None or len(reply) + len(rest) <= len(data)
    for decode in (lambda: ndi.decode_bx(data), lambda: ndi.decode_tx(ndi.decode_reply(data, "TX")),
                   lambda: ndi.decode_phsr(ndi.decode_reply(data, "PHSR"))):
        try:
            decode()
        except expected:
            pass


@settings(max_examples=2000, deadline=None)
@given(st.lists(st.binary(max_size=80), max_size=8))
def test_the_pressure_decoder_yields_only_valid_frames_on_any_bytes(chunks):
    decoder = wire.FrameDecoder()
    for chunk in chunks:
        frames, outcomes = decoder.feed_with_errors(chunk)
        assert len([o for o in outcomes if o is None]) == len(frames)
        for frame in frames:
            assert wire.decode_payload(wire.encode_frame(frame)[:-1]) == frame  # fields in range
