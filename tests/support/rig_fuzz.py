"""Fuzzing the host's two links: emulated devices whose replies are mutated or replaced by noise.

Each device runs its reference state machine (``PressureDevice``,
``AuroraDevice``) on a pseudo-terminal in a thread of the test process; what
it sends back passes through a :class:`Mutator` first. The pressure server
records the highest setpoint its regulators ever held, so a test can check
that no byte sequence drove the chambers outside [0, p_max].
"""

import os
import select
import threading
import time
import tty

import numpy as np

from softarm.emulator.ndi_device import AuroraDevice
from softarm.emulator.pressure_device import PressureDevice
from softarm.emulator.pty_port import PtyPort


class Mutator:
    """Random damage to a byte stream.

    ``mode`` ``"mutate"``: each reply is, with probability ``rate``, damaged
    by one of: a flipped bit, random bytes inserted, a byte dropped, the tail
    cut off, the reply sent twice, the reply replaced by as many random
    bytes. ``"noise"``: replies pass intact, but random bursts (1-64 random
    bytes, drawn from all 256 values, so delimiters, CR and the BX start
    bytes occur) are written in between at ``rate`` per reply.
    """

    OPS = ("flip", "insert", "drop", "truncate", "duplicate", "replace")

    def __init__(self, seed: int, rate: float, mode: str = "mutate", delay: float = 0.0):
        self.rng = np.random.default_rng(seed)
        self.rate = rate
        self.mode = mode
        self.delay = delay
        """Seconds after the first reply during which replies pass intact (0: from the handshake on)."""
        self._first = None
        self.counts = {op: 0 for op in self.OPS + ("noise",)}

    def _random(self, n: int) -> bytes:
        return self.rng.integers(0, 256, n, dtype=np.uint8).tobytes()

    def __call__(self, data: bytes) -> bytes:
        now = time.monotonic()
        if self._first is None:
            self._first = now
        if not data or now - self._first < self.delay or self.rng.random() >= self.rate:
            return data
        if self.mode == "noise":
            self.counts["noise"] += 1
            burst = self._random(int(self.rng.integers(1, 65)))
            return burst + data if self.rng.random() < 0.5 else data + burst
        op = self.OPS[int(self.rng.integers(len(self.OPS)))]
        self.counts[op] += 1
        at = int(self.rng.integers(len(data)))
        if op == "flip":
            return data[:at] + bytes((data[at] ^ (1 << int(self.rng.integers(8))),)) + data[at + 1:]
        if op == "insert":
            return data[:at] + self._random(int(self.rng.integers(1, 21))) + data[at:]
        if op == "drop":
            return data[:at] + data[at + 1:]
        if op == "truncate":
            return data[:at]
        if op == "duplicate":
            return data + data
        return self._random(len(data))


class _Server:
    """A device state machine on a pseudo-terminal, replies through a mutator."""

    def __init__(self, label, mutator):
        self.port = PtyPort(label)
        self.mutator = mutator
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"fuzz-{label}", daemon=True)

    @property
    def name(self):
        return self.port.name

    def start(self):
        self._thread.start()
        return self

    def _run(self):
        t0 = time.monotonic()
        while not self._stop.is_set() and not self.port.closed:
            select.select([self.port.fileno()], [], [], 0.001)
            now = time.monotonic() - t0
            data = self.port.read()
            with self.lock:
                out = self.answer(data, now)
            if out:
                self.port.write(self.mutator(out))

    def close(self):
        self._stop.set()
        self._thread.join(2.0)
        self.port.close()


class FuzzPressureServer(_Server):
    """``PressureDevice`` (2.5 bar, 0.1 s watchdog) with mutated replies; records its highest setpoint."""

    def __init__(self, mutator, p_max=2.5):
        super().__init__("pressure", mutator)
        self.device = PressureDevice(p_max=p_max, watchdog_timeout=0.1)
        self.max_mbar = 0
        self.min_mbar = 0

    def answer(self, data, now):
        out = self.device.receive(data, now) if data else self.device.tick(now)
        held = self.device.setpoints_mbar
        self.max_mbar = max(self.max_mbar, *held)
        self.min_mbar = min(self.min_mbar, *held)
        return out


class FuzzTrackerServer(_Server):
    """``AuroraDevice`` (still sensor, no noise) with mutated replies."""

    def __init__(self, mutator, pose=(1.0, 0.0, 0.0, 0.0)):
        super().__init__("tracker", mutator)
        self.device = AuroraDevice()
        self.device.set_pose(pose)

    def answer(self, data, now):
        return self.device.feed(data, now) if data else b""
