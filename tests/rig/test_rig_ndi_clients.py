"""The field's own NDI clients (ndicapi, scikit-surgerynditracker) against the emulated Aurora.

These run over real pseudo-terminals. They show that the emulation speaks the
protocol as the field's library expects it, independently of this project's
own host code, and they pin down the facts ``docs/tracker.md`` relies on.
"""

import threading
import time

import pytest

from softarm.emulator.ndi_device import AuroraDevice
from softarm.emulator.ndi_server import AuroraPtyServer
from softarm.rig.orientation import bending_angle, sensor_quaternion

ndicapy = pytest.importorskip("ndicapy")
IDENTITY = (1.0, 0.0, 0.0, 0.0)


def ramp_pose(t):
    return sensor_quaternion(0.2 + 0.1 * t, 0.0)


@pytest.fixture
def forked_server():
    # ndiProbe holds the GIL while it waits, so the device must answer from another process.
    server = AuroraPtyServer(AuroraDevice(), ramp_pose, in_process=False).start()
    yield server
    server.stop()


def test_ndicapi_probe_accepts_the_emulated_device(forked_server):
    assert ndicapy.ndiProbe(forked_server.name) == ndicapy.NDI_OKAY


@pytest.mark.parametrize("freeze_tag, capture", [("AURORA Rev 010", "BX:0801"), ("AURORA Rev 008", "TX:0801")])
def test_scikit_surgery_tracker_reads_frames_with_the_port_pinned(monkeypatch, freeze_tag, capture):
    nditracker = pytest.importorskip("sksurgerynditracker.nditracker")
    server = AuroraPtyServer(AuroraDevice(freeze_tag=freeze_tag), ramp_pose, in_process=False).start()
    probed = []
    real_probe = ndicapy.ndiProbe
    monkeypatch.setattr(ndicapy, "ndiProbe", lambda name: probed.append(name) or real_probe(name))
    try:
        tracker = nditracker.NDITracker({"tracker type": "aurora", "serial port": server.name,
                                         "use quaternions": True})
        # The library picks BX or TX from the firmware tag the device reports.
        assert tracker._capture_string == capture
        tracker.start_tracking()
        handles, _, frames, tracking, quality = tracker.get_frame()
        tracker.stop_tracking()
        tracker.close()
    finally:
        server.stop()
    assert probed == [server.name]  # only the configured port
    assert handles == [0x0A] and frames[0] >= 1
    angle = bending_angle(tracking[0][0][:4], IDENTITY, 0.0)
    # The ramp 0.2 + 0.1 t rad during the first second of serving.
    assert 0.2 <= angle <= 0.35
    assert quality[0] == pytest.approx(0.1, abs=1e-6)


def test_scikit_surgery_tracker_reports_out_of_volume_frames_as_good(monkeypatch):
    # Why the project's adapter does not use NDITracker.get_frame: with its reply
    # option 0x0801 the Aurora still sends transforms that are out of volume and
    # flags them in the port status, which NDITracker drops.
    nditracker = pytest.importorskip("sksurgerynditracker.nditracker")
    device = AuroraDevice()
    device.faults.out_of_volume = "full"
    server = AuroraPtyServer(device, ramp_pose, in_process=False).start()
    try:
        tracker = nditracker.NDITracker({"tracker type": "aurora", "serial port": server.name,
                                         "use quaternions": True})
        tracker.start_tracking()
        _, _, _, tracking, quality = tracker.get_frame()
        tracker.close()
    finally:
        server.stop()
    assert quality[0] == pytest.approx(0.1, abs=1e-6)  # looks like a valid frame
    assert 0.2 <= bending_angle(tracking[0][0][:4], IDENTITY, 0.0) <= 0.35


def test_ndicapi_commands_release_the_gil():
    # The reader thread may use ndicapi while the control loop runs. Here a Python
    # timer thread writes the device's reply 0.3 s after ndicapi starts waiting for
    # it: if ndiCommand held the GIL the timer could not run and ndicapi would fail
    # after its 5 s timeout instead.
    from softarm.rig.protocols import ndi
    from softarm.emulator.pty_port import PtyPort

    port = PtyPort("tracker")
    dev = ndicapy.ndiOpen(port.name)
    try:
        timer = threading.Timer(0.3, lambda: port.write(ndi.OKAY))
        timer.start()
        start = time.monotonic()
        assert ndicapy.ndiCommand(dev, "INIT:") == "OKAY"
        elapsed = time.monotonic() - start
        timer.join()
    finally:
        ndicapy.ndiClose(dev)
        port.close()
    assert 0.25 < elapsed < 2.0
