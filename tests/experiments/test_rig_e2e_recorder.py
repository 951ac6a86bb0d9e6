"""The HIL run's live recorder: rows reach the file as the run goes, written and synced off the loop thread."""

import os
import threading
import time

import numpy as np

from softarm.simulation import live_recorder as hil_recorder
from softarm.simulation.live_recorder import LiveRecorder
from softarm.simulation.recorder import BASE_COLUMNS


def test_rows_are_streamed_and_synced_off_the_loop_thread(tmp_path, monkeypatch):
    synced_in = []
    real_fsync = os.fsync

    def spy(fd):
        synced_in.append(threading.current_thread().name)
        real_fsync(fd)

    monkeypatch.setattr(hil_recorder.os, "fsync", spy)
    path = tmp_path / "live.csv"
    recorder = LiveRecorder(BASE_COLUMNS, stream_path=path, flush_interval_s=0.02, sync_interval_s=0.05)
    for k in range(50):
        recorder.append((k * 0.01,) + (0.5,) * (len(BASE_COLUMNS) - 1))
        time.sleep(0.002)
    # Written at least every 0.02 s: nearly all rows are in the file before close.
    lines = path.read_text().splitlines()
    assert len(lines) - 1 >= 50 - 0.02 / 0.002 - 1
    assert synced_in and "MainThread" not in synced_in  # the background thread synced
    recorder.close()
    assert synced_in[-1] == "MainThread"  # the final fsync at close, after the loop
    recorder.close()  # safe twice
    data = np.genfromtxt(path, delimiter=",", names=True)
    assert len(data) == 50 and data["time"][-1] == 0.49
