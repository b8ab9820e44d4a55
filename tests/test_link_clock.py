"""fleet.clock: mission time follows the vehicles' reported time and their speed-up."""

import time

import numpy as np
import pytest

from fleet.link.clock import VehicleClock, WallClock


class FakeWall:
    """A monotonic wall clock the test advances by hand."""

    def __init__(self, t: float = 1000.0):
        self.t = t

    def __call__(self) -> float:
        return self.t


def feed(clock, wall, rate, seconds, sources=(1, 2), jitter=0.0, seed=0, boot=100.0):
    """Every 10 ms of wall time each source reports its time (boot + rate * elapsed), received
    after a random delay."""
    rng = np.random.default_rng(seed)
    start = wall.t
    for k in range(int(seconds / 0.01)):
        wall.t = start + 0.01 * k
        for src in sources:
            delay = abs(rng.normal(0.0, jitter)) if jitter else 0.0
            clock.observe(src, boot * src + rate * (wall.t - start), wall.t + delay)


def test_rate_is_fitted_to_the_vehicles_speed_up():
    wall = FakeWall()
    clock = VehicleClock(wall=wall)
    feed(clock, wall, rate=10.0, seconds=2.0)
    assert clock.rate == pytest.approx(10.0, rel=1e-6)
    assert clock.wall_seconds(3.0) == pytest.approx(0.3)


def test_fit_ignores_network_jitter_and_late_packets():
    wall = FakeWall()
    clock = VehicleClock(wall=wall)
    feed(clock, wall, rate=4.0, seconds=2.0, jitter=0.003)
    assert clock.rate == pytest.approx(4.0, rel=0.02)


def test_mission_time_tracks_the_vehicles_time_not_the_rate_estimate():
    wall = FakeWall()
    clock = VehicleClock(initial_rate=1.0, wall=wall)
    feed(clock, wall, rate=20.0, seconds=3.0, jitter=0.002)
    # 3 s of wall time at speed-up 20 are 60 s of vehicle time, whatever the early estimate.
    assert clock.now() == pytest.approx(60.0, abs=0.3)


def test_time_never_goes_back_and_waits_for_a_stalled_simulator():
    wall = FakeWall()
    clock = VehicleClock(initial_rate=10.0, wall=wall)
    feed(clock, wall, rate=10.0, seconds=1.0)
    before = clock.now()
    wall.t += 0.5  # the simulator stalls for 0.5 s: nothing arrives, the clock extrapolates
    stalled = clock.now()
    assert stalled == pytest.approx(before + 5.0, abs=0.2)
    # It resumes where it stopped; the clock holds (never goes back) until caught up.
    resume = wall.t
    readings = []
    for k in range(100):
        wall.t = resume + 0.01 * k
        for src in (1, 2):
            clock.observe(src, 100.0 * src + 10.0 * (1.0 + 0.01 * k), wall.t)
        readings.append(clock.now())
    assert np.all(np.diff(readings) >= 0)
    # Held at the stalled reading until the vehicles' time (10 s at resume) catches up...
    assert np.allclose(readings[:45], stalled, atol=0.1)
    # ...then following the vehicles again.
    assert readings[-1] == pytest.approx(19.9, abs=0.1)


def test_vehicles_booted_at_different_times_agree():
    wall = FakeWall()
    clock = VehicleClock(initial_rate=5.0, wall=wall)
    feed(clock, wall, rate=5.0, seconds=1.0, sources=(1, 7), boot=1000.0)
    assert clock.now() == pytest.approx(5.0, abs=0.1)


def test_a_rebooted_vehicle_starts_afresh():
    wall = FakeWall()
    clock = VehicleClock(wall=wall)
    t0 = wall.t
    for k in range(100):
        wall.t = t0 + 0.01 * k
        clock.observe(1, 500.0 + 2.0 * 0.01 * k, wall.t)
    before = clock.now()
    for k in range(100, 200):  # boot time restarts at 0
        wall.t = t0 + 0.01 * k
        clock.observe(1, 2.0 * 0.01 * (k - 100), wall.t)
    assert clock.rate == pytest.approx(2.0, rel=1e-6)
    assert clock.now() == pytest.approx(before + 2.0, abs=0.1)


def test_wall_clock_runs_at_rate_one():
    clock = WallClock()
    a = clock.now()
    time.sleep(0.01)
    assert clock.now() - a >= 0.01 and clock.rate == 1.0 and clock.wall_seconds(2.0) == 2.0
