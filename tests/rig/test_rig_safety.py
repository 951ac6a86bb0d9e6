"""The vent-first policy and the fault types (softarm.rig.safety)."""

import os
import signal

import pytest

from softarm.plants.base import PlantError
from softarm.rig import safety
from softarm.rig.safety import (EXIT_INTERRUPTED, EXIT_RIG_FAULT, FAULT_TYPES, Interrupted,
                                SignalGuard, StaleFrame, vent_first)


def test_every_fault_is_a_plant_error_with_its_own_kind_and_advice():
    kinds = set()
    for fault_type in FAULT_TYPES:
        fault = fault_type("detail text", 1.25)
        assert isinstance(fault, PlantError)  # the loop's stop path handles it
        assert fault.t == 1.25
        assert "detail text" in str(fault)
        assert fault.check and fault.summary in str(fault)
        kinds.add(fault.kind)
    assert len(kinds) == len(FAULT_TYPES)
    # Exit codes documented in safety: 3 for rig faults, 130 for signals.
    assert {f("", 0).exit_code for f in FAULT_TYPES} == {EXIT_RIG_FAULT, EXIT_INTERRUPTED}


def test_vent_first_stops_at_the_first_successful_vent_then_raises_the_fault():
    calls = []
    fault = StaleFrame("last frame 0.2 s old, limit 0.1 s", 3.0)
    with pytest.raises(StaleFrame) as raised:
        vent_first(fault, [lambda: calls.append("vent"), lambda: calls.append("fallback")])
    assert raised.value is fault
    assert calls == ["vent"]
    assert fault.vented is True and fault.vent_status == "vented" and fault.vent_errors == []
    assert fault.vent_monotonic >= fault.detected_monotonic
    assert "all chambers were vented" in fault.report()
    assert fault.report().startswith("stale_frame at t = 3.000 s")


def broken_vent():
    raise OSError("write failed: [Errno 5] Input/output error")


def unacknowledged_vent():
    raise safety.VentUnconfirmed("VENT written, no acknowledgement")


def test_a_failing_vent_action_never_hides_the_fault_and_is_reported():
    fault = safety.PortVanished("pressure port closed", 0.5)
    with pytest.raises(safety.PortVanished):
        vent_first(fault, [broken_vent])
    assert fault.vented is False and fault.vent_status == "failed"
    assert "Input/output error" in fault.vent_errors[0]
    assert "VENTING FAILED" in fault.report() and "by hand" in fault.report()


def test_fallbacks_run_after_a_failure_and_an_unacknowledged_vent_says_so():
    calls = []
    fault = safety.SerialError("bad CRC", 0.5)
    with pytest.raises(safety.SerialError):
        vent_first(fault, [broken_vent, unacknowledged_vent, lambda: calls.append("close")])
    assert calls == ["close"]  # a fallback after an unconfirmed vent still runs
    assert fault.vent_status == "vented"
    fault = safety.SerialError("bad CRC", 0.5)
    with pytest.raises(safety.SerialError):
        vent_first(fault, [unacknowledged_vent, broken_vent])
    assert fault.vent_status == "unconfirmed" and not fault.vented
    assert "venting not confirmed (VENT written, no acknowledgement" in fault.report()


def test_no_vent_action_means_not_vented():
    fault = safety.NonFinite("q is NaN", 0.0)
    with pytest.raises(safety.NonFinite):
        vent_first(fault, [])
    assert fault.vented is False
    assert fault.as_dict()["vented"] is False


def test_signal_guard_turns_sigterm_into_interrupted_at_a_safe_point():
    previous = signal.getsignal(signal.SIGTERM)
    vented = []
    with SignalGuard() as guard:
        guard.raise_if_signalled(0.0, [lambda: vented.append(1)])  # nothing pending: returns
        os.kill(os.getpid(), signal.SIGTERM)
        assert guard.signalled and guard.signal_name == "SIGTERM"
        with pytest.raises(Interrupted) as raised:
            guard.raise_if_signalled(2.0, [lambda: vented.append(1)])
    assert vented == [1]
    assert raised.value.exit_code == 130
    assert "SIGTERM" in raised.value.report()
    assert signal.getsignal(signal.SIGTERM) is previous


def test_a_second_signal_raises_at_once():
    with SignalGuard() as guard:
        os.kill(os.getpid(), signal.SIGINT)
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
        assert guard.signal_name == "SIGINT"


def test_nothing_to_vent_stops_the_search_and_says_so():
    calls = []

    def never_armed():
        raise safety.NothingToVent("the pressure controller was never armed in this run")

    fault = safety.PortVanished("cannot open /dev/ttyACM0", 0.0)
    with pytest.raises(safety.PortVanished):
        vent_first(fault, [never_armed, lambda: calls.append("fallback")])
    assert calls == [] and fault.vent_status == "not_needed" and fault.vented
    assert "no chamber was pressurised (the pressure controller was never armed" in fault.report()
