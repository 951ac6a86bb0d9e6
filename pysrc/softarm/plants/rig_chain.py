"""The rig's actuation and measurement chain in simulated time, around a physics plant.

A plain FMU co-simulation gives the controller the true angle and velocity
every period, which the rig never has. :class:`RigChain` wraps a physics
plant (the FMU, 1 ms steps) in the chain the rig has, modelled in simulated
time, so rig-like studies need no hardware-in-the-loop:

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

The noise and the delay come from one generator seeded with ``seed``, so a
run is reproducible from its seed. Not modelled: scheduling jitter and the
pseudo-terminal latency (a fraction of a millisecond).

The end-to-end tests compare the hardware-in-the-loop runs against this
chain (tests/support/rig_cosim.py).
"""

from typing import Tuple

import numpy as np

from softarm.plants.base import PlantSample
from softarm.rig.actuation import Actuation
from softarm.rig.velocity import make_estimator

__all__ = ["RigChain"]


class RigChain:
    """A :class:`~softarm.plants.base.Plant` at the control rate over a finer physics plant.

    Parameters
    ----------
    physics : Plant
        The physics (an :class:`~softarm.plants.fmu.FmuPlant`); its
        ``step_size`` must divide the control period.
    config : softarm.rig.config.RigConfig
        Control rate (``rates.control_hz``), tracker frame rate
        (``rates.tracker_hz``), velocity estimator (``filter``), actuation
        (``calibration``, ``limits``).
    noise_rad : float
        Standard deviation of the tracker angle noise [rad].
    seed : int
        Seed of the noise and of the tracker's poll phase.
    record_truth : bool
        Record the true angle and velocity as extra columns ``q_true``,
        ``qd_true`` (the loop's ``q``/``qd`` are what the host sees).

    Raises
    ------
    ValueError
        When the control period is not a whole number of physics steps.
    """

    extra_columns: Tuple[str, ...] = ()

    def __init__(self, physics, config, noise_rad: float, seed: int = 0, record_truth: bool = False):
        self.physics = physics
        self.step_size = config.control_period
        self.substeps = int(round(self.step_size / physics.step_size))
        if self.substeps < 1 or abs(self.substeps * physics.step_size - self.step_size) > 1e-12:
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
        self.record_truth = bool(record_truth)
        if self.record_truth:
            self.extra_columns = ("q_true", "qd_true")
        self._truth = (float("nan"), float("nan"))

    def _frame(self, t_frame: float, q: float):
        noise = self.rng.normal(0.0, self.noise_rad) if self.noise_rad else 0.0
        return t_frame + self.delay, q + noise

    def start(self, start_time: float = 0.0) -> PlantSample:
        """Start the physics; the host's first sample has the true angle and zero velocity."""
        sample = self.physics.start(start_time)
        self.actuation.reset()
        self.moment = 0.0
        self.t = start_time
        self.estimator.reset(start_time, sample.q)
        self.next_frame = start_time + self.frame_period
        self.in_flight = []
        self._truth = (sample.q, sample.qd)
        return PlantSample(start_time, sample.q, 0.0, sample.z)

    def apply(self, u: float) -> None:
        """Allocate ``u`` to chamber pressures, quantise, and hold the resulting moment."""
        pressures = self.actuation.pressures(u)
        quantised = [round(p * 1000.0) / 1000.0 for p in pressures]
        self.moment = self.actuation.geometry.moment(quantised)

    def advance(self) -> PlantSample:
        """One control period of physics; the host's estimate at its end."""
        for _ in range(self.substeps):
            self.physics.apply(self.moment)
            sample = self.physics.advance()
            if sample.t >= self.next_frame - 1e-9:
                self.in_flight.append(self._frame(self.next_frame, sample.q))
                self.next_frame += self.frame_period
        self.t = sample.t
        self._truth = (sample.q, sample.qd)
        arrived = [f for f in self.in_flight if f[0] <= self.t]
        if arrived:
            # The host only ever sees the newest frame at a tick.
            self.estimator.update(*max(arrived))
            self.in_flight = [f for f in self.in_flight if f[0] > self.t]
        estimate = self.estimator.predict(self.t)
        return PlantSample(self.t, estimate.q, estimate.qd, sample.z)

    def extra_values(self) -> Tuple[float, ...]:
        """``(q_true, qd_true)`` with ``record_truth``, else nothing."""
        return self._truth if self.record_truth else ()

    def stop(self) -> None:
        """Stop the physics."""
        self.physics.stop()
