"""Serve one emulated Aurora on a pseudo-terminal, alone (tests, benchmarks, bench checks).

The full rig emulator (:mod:`softarm.emulator.rig`) serves the tracker next
to the pressure controller and the physics; this server only runs an
:class:`~softarm.emulator.ndi_device.AuroraDevice` whose pose comes from a
function of time, so the tracker side can be exercised on its own.

ndicapi's ``ndiProbe`` (used by scikit-surgerynditracker) holds the GIL
while it waits for the reply, so a server on a thread of the same process
cannot answer it: use ``in_process=False`` (a forked child) for that client.
"""

from __future__ import annotations

import multiprocessing
import select
import threading
import time
from typing import Callable, Optional, Sequence

from .ndi_device import AuroraDevice
from .pty_port import PtyPort

__all__ = ["AuroraPtyServer"]

PoseFunction = Callable[[float], Sequence[float]]


def _serve(port: PtyPort, device: AuroraDevice, pose: Optional[PoseFunction],
           stop: Callable[[], bool], clock: Callable[[], float] = time.monotonic) -> None:
    t0 = clock()
    while not stop() and not port.closed:
        select.select([port.fileno()], [], [], 0.002)
        now = clock() - t0
        if pose is not None:
            device.set_pose(pose(now))
        data = port.read()
        if data:
            port.write(device.feed(data, now))


class AuroraPtyServer:
    """An :class:`AuroraDevice` answering on a pseudo-terminal until :meth:`stop`.

    Parameters
    ----------
    device
        The device to serve (its ``faults`` may be changed while serving,
        with ``in_process=True``).
    pose
        Sensor orientation ``(w, x, y, z)`` as a function of the server's
        time [s]; ``None`` keeps the device's pose.
    in_process
        Serve from a thread (default) or from a forked child process.
    """

    def __init__(self, device: AuroraDevice, pose: Optional[PoseFunction] = None, *, in_process: bool = True):
        self.device = device
        self.port = PtyPort("tracker")
        self._pose = pose
        self._in_process = in_process
        self._stop = threading.Event()
        self._worker = None

    @property
    def name(self) -> str:
        """Device path the host opens."""
        return self.port.name

    def start(self) -> "AuroraPtyServer":
        """Start serving."""
        if self._in_process:
            self._worker = threading.Thread(
                target=_serve, args=(self.port, self.device, self._pose, self._stop.is_set),
                name="aurora-pty-server", daemon=True)
        else:
            event = multiprocessing.get_context("fork").Event()
            self._stop = event
            self._worker = multiprocessing.get_context("fork").Process(
                target=_serve, args=(self.port, self.device, self._pose, event.is_set), daemon=True)
        self._worker.start()
        return self

    def stop(self) -> None:
        """Stop serving and close the pseudo-terminal (the host sees the port vanish). Safe twice."""
        self._stop.set()
        if self._worker is not None:
            self._worker.join(timeout=2.0)
            if not self._in_process and self._worker.is_alive():
                self._worker.terminate()
            self._worker = None
        self.port.close()

    def __enter__(self) -> "AuroraPtyServer":
        return self.start()

    def __exit__(self, *exc_info) -> None:
        self.stop()
