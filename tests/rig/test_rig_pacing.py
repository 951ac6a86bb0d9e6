"""Pacer logic with an injected fake clock (real timing is in benchmarks/pacing.py)."""

import pytest

from softarm.rig.pacing import Pacer


class FakeClock:
    """A clock that only moves when slept on, spun on, or told to (compute time)."""

    def __init__(self, oversleep: float = 0.0, spin_step: float = 1e-6):
        self.now = 100.0
        self.oversleep = oversleep
        self.spin_step = spin_step
        self.sleeps = []

    def clock(self) -> float:
        # Each reading costs a little time, so the spin loop terminates.
        self.now += self.spin_step
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds + self.oversleep

    def work(self, seconds: float) -> None:
        self.now += seconds


def make(period=0.01, **kwargs):
    fake = FakeClock(**{k: kwargs.pop(k) for k in ("oversleep", "spin_step") if k in kwargs})
    return fake, Pacer(period, clock=fake.clock, sleep=fake.sleep, **kwargs)


def test_deadlines_stay_on_the_absolute_grid():
    # 10 000 ticks with 3 ms of work and 200 us oversleep per sleep: the last wake
    # must still be within one spin step of t0 + k * period (no accumulated drift).
    fake, pacer = make(0.01, oversleep=200e-6, spin_margin=0.0005)
    t0 = pacer.start()
    for _ in range(10000):
        fake.work(0.003)
        tick = pacer.wait()
    assert tick.index == 10000
    assert tick.deadline == pytest.approx(t0 + 10000 * 0.01, abs=1e-9)
    assert tick.woke - tick.deadline == pytest.approx(0.0, abs=2e-6)
    stats = pacer.stats()
    assert stats.ticks == 10000 and stats.missed_deadlines == 0
    # Sleep ends 500 us - 200 us before the deadline; the spin covers the rest.
    assert all(s == pytest.approx(0.01 - 0.003 - 0.0005, abs=1e-5) for s in fake.sleeps[1:])


def test_oversleep_beyond_the_spin_margin_shows_as_lateness():
    # Oversleep 700 us with a 500 us margin: every wake is 200 us late (not a miss: < 2.5 ms).
    fake, pacer = make(0.01, oversleep=700e-6, spin_margin=0.0005)
    pacer.start()
    for _ in range(100):
        fake.work(0.001)
        pacer.wait()
    stats = pacer.stats()
    assert stats.missed_deadlines == 0
    assert stats.lateness_p50_ms == pytest.approx(0.2, abs=0.01)
    # The period itself stays 10 ms (constant lateness), except the first.
    assert stats.period_error_p50_ms == pytest.approx(0.0, abs=0.01)


def test_an_overrun_skips_to_the_next_grid_point_and_counts_the_misses():
    fake, pacer = make(0.01, spin_margin=0.0)
    t0 = pacer.start()
    fake.work(0.001)
    assert pacer.wait().index == 1
    fake.work(0.0255)  # overran deadlines 2 and 3 (at +20 and +30 ms), next is 4
    tick = pacer.wait()
    assert (tick.index, tick.skipped) == (4, 2)
    assert tick.deadline == pytest.approx(t0 + 0.04, abs=1e-12)
    assert pacer.missed_deadlines == 2
    # Lateness within the tolerance (here 2.5 ms) is late, but not missed.
    fake.work(0.0102)
    tick = pacer.wait()
    assert (tick.index, tick.skipped) == (5, 0)
    assert pacer.missed_deadlines == 2
    stats = pacer.stats()
    assert stats.missed_deadlines == 2
    assert stats.lateness_max_ms == pytest.approx(0.2, abs=0.01)


def test_a_late_wake_by_the_os_is_a_missed_deadline():
    fake, pacer = make(0.01, oversleep=0.004, spin_margin=0.0)  # 4 ms > 2.5 ms tolerance
    pacer.start()
    pacer.wait()
    assert pacer.missed_deadlines == 1
    assert pacer.stats().lateness_max_ms == pytest.approx(4.0, abs=0.01)


def test_compute_time_statistics():
    fake, pacer = make(0.01, spin_margin=0.0)
    pacer.start()
    for work in [0.001, 0.002, 0.003, 0.002] * 25:
        fake.work(work)
        pacer.wait()
    stats = pacer.stats()
    # Compute is measured from the previous wake to wait(): the work plus a clock reading.
    assert stats.compute_mean_ms == pytest.approx(2.0, abs=0.01)
    assert stats.compute_max_ms == pytest.approx(3.0, abs=0.01)
    assert stats.compute_fraction == pytest.approx(0.2, abs=0.001)
    assert set(stats.as_dict()) >= {"period_error_p99_ms", "missed_deadlines", "compute_fraction"}


def test_validation_and_life_cycle():
    with pytest.raises(ValueError, match="period"):
        Pacer(0.0)
    with pytest.raises(ValueError, match="spin_margin"):
        Pacer(0.01, spin_margin=-1.0)
    with pytest.raises(RuntimeError, match="start"):
        Pacer(0.01).wait()
    assert Pacer(0.01).stats().ticks == 0


def test_frozen_heap_keeps_the_start_up_heap_out_of_collections():
    """Inside ``frozen_heap`` the objects that existed before are in the
    permanent generation (gc.get_freeze_count), so a full collection does not
    walk them; on exit they are collectable again."""
    import gc

    from softarm.rig.realtime import frozen_heap

    gc.collect()  # what is left is live, and frozen_heap's own collection frees none of it
    before = len(gc.get_objects())
    with frozen_heap():
        # Everything tracked at entry is frozen (1 % slack for objects freed in between).
        assert gc.get_freeze_count() >= 0.99 * before
        assert gc.isenabled()
    assert gc.get_freeze_count() == 0
