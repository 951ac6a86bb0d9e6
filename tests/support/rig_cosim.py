"""The rig's actuation and measurement chain in simulated time, for fair comparisons.

The end-to-end tests compare the HIL run against the emulator with a
co-simulation "at the same rate and noise". A plain FMU co-simulation would
give the controller the true velocity every period, which the rig never
has. :class:`CosimRig` wraps a physics plant (the FMU, 1 ms steps) in the
same chain the rig has, modelled in simulated time:

- actuation: the host's allocation, clamp and slew-rate limit
  (``softarm.rig.actuation``), setpoints quantised to 1 mbar as the pressure
  protocol does, and the emulator's moment model (``ChamberGeometry.moment``);
- tracker: a frame every ``1 / tracker_hz`` with the true angle plus
  Gaussian noise of ``noise_rad``, arriving at the host after a delay that
  is constant over a run: the tracker adapter polls at exactly twice the frame
  rate on its own grid, so the phase between frame boundaries and polls stays
  fixed; it is drawn uniformly within the poll period. Frames are stamped
  with their arrival time, as the tracker adapter does;
- estimator: the configured velocity estimator (``softarm.rig.velocity``),
  updated with the newest frame at each control tick and predicted to it.

Not modelled: scheduling jitter and the pseudo-terminal latency (a fraction
of a millisecond).
"""

import math

import numpy as np

from softarm.plants.base import PlantSample
from softarm.rig.actuation import Actuation
from softarm.rig.velocity import make_estimator


class CosimRig:
    """A :class:`~softarm.plants.base.Plant` at the control rate over a finer physics plant."""

    extra_columns = ()

    def __init__(self, physics, config, noise_rad: float, seed: int = 0):
        self.physics = physics
        self.step_size = config.control_period
        self.substeps = int(round(self.step_size / physics.step_size))
        if abs(self.substeps * physics.step_size - self.step_size) > 1e-12:
            raise ValueError("the control period must be a multiple of the physics step")
        self.actuation = Actuation.from_config(config)
        filt = config.filter
        self.estimator = make_estimator(filt.kind, alpha=filt.alpha, beta=filt.beta,
                                        accel_noise=filt.accel_noise,
                                        measurement_noise=filt.measurement_noise)
        self.frame_period = 1.0 / config.rates.tracker_hz
        self.poll_period = 0.5 * self.frame_period
        self.noise_rad = noise_rad
        self.rng = np.random.default_rng(seed)
        self.delay = float(self.rng.uniform(0.0, self.poll_period))

    def _frame(self, t_frame: float, q: float):
        noise = self.rng.normal(0.0, self.noise_rad) if self.noise_rad else 0.0
        return t_frame + self.delay, q + noise

    def start(self, start_time: float = 0.0) -> PlantSample:
        sample = self.physics.start(start_time)
        self.actuation.reset()
        self.moment = 0.0
        self.t = start_time
        self.estimator.reset(start_time, sample.q)
        self.next_frame = start_time + self.frame_period
        self.in_flight = []
        return PlantSample(start_time, sample.q, 0.0, sample.z)

    def apply(self, u: float) -> None:
        pressures = self.actuation.pressures(u)
        quantised = [round(p * 1000.0) / 1000.0 for p in pressures]
        self.moment = self.actuation.geometry.moment(quantised)

    def advance(self) -> PlantSample:
        for _ in range(self.substeps):
            self.physics.apply(self.moment)
            sample = self.physics.advance()
            if sample.t >= self.next_frame - 1e-9:
                self.in_flight.append(self._frame(self.next_frame, sample.q))
                self.next_frame += self.frame_period
        self.t = sample.t
        arrived = [f for f in self.in_flight if f[0] <= self.t]
        if arrived:
            # The host only ever sees the newest frame at a tick.
            self.estimator.update(*max(arrived))
            self.in_flight = [f for f in self.in_flight if f[0] > self.t]
        estimate = self.estimator.predict(self.t)
        return PlantSample(self.t, estimate.q, estimate.qd, sample.z)

    def extra_values(self):
        return ()

    def stop(self) -> None:
        self.physics.stop()


def rms(values) -> float:
    values = np.asarray(values, dtype=float)
    return math.sqrt(float(np.mean(values ** 2)))
