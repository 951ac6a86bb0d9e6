"""examples/identification/run_emulator.py end to end: the emulator's own HIL logs identified.

The real serial path (pseudo-terminals), 40 Hz frames and the emulator's
default tracker noise, an emulated arm other than nominal
(examples/identification/other_arm.toml). Issue acceptance: the validation
RMSE within 1.2x the angle noise the host sees, and clearly below the
nominal model's. About 2 minutes (90 s of emulated real time).
"""

import sys

import pytest

from support import REPO_ROOT

pytestmark = pytest.mark.slow


def test_identification_from_the_emulators_logs(tmp_path):
    sys.path.insert(0, str(REPO_ROOT / "examples" / "identification"))
    try:
        import run_emulator
    finally:
        sys.path.pop(0)
    r = run_emulator.identify_on_emulator(tmp_path, plots=False, quiet=True)
    assert r["noise_rad"] == 0.005  # the emulator's default (softarm.rig.config.EmulatorConfig)
    assert r["validation_rmse_rad"] <= 1.2 * r["angle_noise_rad"], r
    # The nominal model misses the other arm by far more than the noise (a discriminating check).
    assert r["validation_rmse_rad"] < 0.5 * r["nominal_validation_rmse_rad"], r
    assert (tmp_path / "identified" / "identified.toml").is_file()
