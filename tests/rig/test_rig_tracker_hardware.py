"""The host adapter against a real NDI Aurora (skipped unless ``--hardware``).

Set ``SOFTARM_TRACKER_PORT`` to the tracker's serial port (for example
``/dev/ttyUSB0``); ``SOFTARM_TRACKER_BACKEND`` may force ``pyserial`` or
``ndicapi``. Keep the sensor still inside the measurement volume.
"""

import math
import os
import time

import pytest

from softarm.rig.tracker import AuroraTracker, FrameStatus, TrackerSettings

pytestmark = pytest.mark.hardware


@pytest.fixture
def settings():
    port = os.environ.get("SOFTARM_TRACKER_PORT")
    if not port:
        pytest.skip("set SOFTARM_TRACKER_PORT to the Aurora's serial port")
    return TrackerSettings(port=port, backend=os.environ.get("SOFTARM_TRACKER_BACKEND", "auto"))


def test_real_aurora_tracks_at_40_hz(settings):
    tracker = AuroraTracker(settings)
    tracker.connect()
    try:
        first = tracker.start()
        time.sleep(2.0)
        last = tracker.read()
        stats = tracker.poll_stats()
    finally:
        tracker.close()
    # The Aurora's frame counter runs at 40 Hz (NDI Aurora user guide): 80 +- 4 in 2 s.
    assert 76 <= last.frame_number - first.frame_number <= 84
    assert last.status is FrameStatus.OK
    assert math.sqrt(sum(c * c for c in last.quaternion)) == pytest.approx(1.0, abs=1e-3)
    assert stats.bad_replies == 0
