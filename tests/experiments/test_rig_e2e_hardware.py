"""On the real rig only (``pytest --hardware``, with ``SOFTARM_RIG_CONFIG`` naming its TOML file).

Skipped by default (tests/conftest.py). These are the acceptance checks for
a rig: the same HIL path as against the emulator, with the real pressure
controller and NDI Aurora.
"""

import json
import os

import pytest

from softarm.experiments import hil

pytestmark = pytest.mark.hardware


def rig_config():
    path = os.environ.get("SOFTARM_RIG_CONFIG")
    if not path:
        pytest.fail("set SOFTARM_RIG_CONFIG to the rig's configuration file (ports, calibration, limits)")
    return path


def test_step_on_the_rig_completes_vents_and_settles(tmp_path):
    code = hil.main(["--config", rig_config(), "--controller", "observer", "--reference", "step",
                     "--duration", "5", "--out", str(tmp_path), "--no-plots"])
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert code == 0, meta["message"]
    assert meta["fault"] is None and meta["stop_error"] is None  # vented on the way out
    # The paper's experimental step RMSE with this controller is 0.0769 rad (Table 1);
    # allow twice that for a first run on a newly calibrated rig.
    assert meta["metrics"]["rmse"] < 2 * 0.0769
    assert meta["pacing"]["missed_deadlines"] == 0


def test_sigterm_style_stop_request_vents_the_rig(tmp_path):
    from softarm.rig.config import load_config
    from softarm.rig.plant import RigPlant
    from softarm.rig.safety import Interrupted

    plant = RigPlant(load_config(rig_config()))
    plant.start()
    try:
        for _ in range(10):
            plant.apply(0.0)
            plant.advance()
        plant.guard.request_stop("test")
        with pytest.raises(Interrupted) as raised:
            plant.advance()
        assert raised.value.vented
    finally:
        plant.stop()
