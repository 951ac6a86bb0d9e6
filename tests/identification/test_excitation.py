"""Excitation signals (derivatives checked by central differences) and the open-loop controller."""

import math

import pytest

from softarm.control import CONTROLLERS, OpenLoopController
from softarm.control.registry import names
from softarm.control.base import Measurement
from softarm.excitation import (ChirpReference, CyclesReference, MultisineReference, StaircaseReference,
                                identification_excitation)
from softarm.references import make_reference


@pytest.mark.parametrize("signal", [MultisineReference(), CyclesReference(), ChirpReference(),
                                    identification_excitation()])
def test_derivatives(signal):
    h = 1e-5
    for t in (0.5, 1.7, 3.3, 7.9, 12.25, 25.1, 33.3):
        if t + h > signal.duration:
            continue
        a, b, c = signal.sample(t - h), signal.sample(t), signal.sample(t + h)
        assert (c.q - a.q) / (2 * h) == pytest.approx(b.dq, abs=1e-5)
        assert (c.dq - a.dq) / (2 * h) == pytest.approx(b.ddq, abs=1e-4)


def test_amplitudes_and_durations():
    ms = MultisineReference(amplitude=0.3, duration=20.0)
    peak = max(abs(ms.sample(0.01 * i).q) for i in range(2001))
    assert 0.28 < peak <= 0.3 + 1e-9
    assert ms.sample(25.0).q == 0.0
    assert identification_excitation().duration == pytest.approx(60.0)
    st = StaircaseReference(levels=(0.1, 0.3), hold=2.0)
    assert st.sample(1.0).q == 0.1 and st.sample(3.0).q == 0.3 and st.sample(5.0).q == 0.0
    assert make_reference("multisine", amplitude=0.2).amplitude == 0.2
    with pytest.raises(ValueError):
        MultisineReference(f_min=1.0, f_max=0.5)


def test_open_loop_controller_is_feedforward_only(nominal):
    # An excitation, not a tracking controller: registered (the one registry) but marked so, and
    # left out of what the tracking comparisons take.
    assert CONTROLLERS["open-loop"].tracking is False and "open-loop" not in names(tracking_only=True)
    ctl = OpenLoopController(nominal, dt=0.01, gain=1.0)
    ref = (0.3, 0.2, -0.1)
    p = nominal
    expected = p.mass(0.3) * -0.1 + p.D * 0.2 + p.gravity(0.3) + p.stiffness(0.3) * 0.3
    assert ctl.step(0.0, Measurement(0.0, 0.0), ref) == pytest.approx(expected, rel=1e-12)
    assert ctl.step(0.0, Measurement(1.0, 5.0), ref) == pytest.approx(expected, rel=1e-12)
    bounded = OpenLoopController(nominal, dt=0.01, u_max=1e-4)
    assert bounded.step(0.0, Measurement(0.0, 0.0), ref) == pytest.approx(1e-4)
    own = OpenLoopController(nominal, dt=0.01, excitation="identification")
    sig = identification_excitation().sample(3.0)
    assert own.step(3.0, Measurement(0.0, 0.0), ref) == pytest.approx(
        p.mass(sig.q) * sig.ddq + p.D * sig.dq + p.gravity(sig.q) + p.stiffness(sig.q) * sig.q)
    with pytest.raises(ValueError):
        OpenLoopController(nominal, dt=0.01, excitation="nope")
    assert math.isnan(own.zhat)


def test_hil_offers_the_open_loop_excitation():
    from softarm.experiments.hil import build_controller, build_parser
    from softarm.rig.config import load_config

    args = build_parser().parse_args(["--controller", "open-loop", "--reference", "sine"])
    assert args.controller == "open-loop"
    config = load_config(None, {"ports.pressure_port": "loop://", "ports.tracker_port": "loop://"})
    ctl = build_controller("open-loop", config)
    assert isinstance(ctl, OpenLoopController)
    assert ctl.dt == config.control_period
    assert ctl.excitation.duration == pytest.approx(60.0)
