"""fleet.clock: the vehicle-time clock follows the vehicles' speed-up, robustly."""

import time

import numpy as np
import pytest

from fleet.clock import VehicleClock, WallClock


def feed(clock, rate, seconds, sources=(1, 2), jitter=0.0, seed=0):
    """Samples every 10 ms of wall time from now on, as packets would arrive."""
    rng = np.random.default_rng(seed)
    t0 = time.monotonic()
    for k in range(int(seconds / 0.01)):
        wall = t0 + 0.01 * k
        for src in sources:
            delay = abs(rng.normal(0.0, jitter)) if jitter else 0.0
            clock.observe(src, 100.0 * src + rate * 0.01 * k, wall + delay)


def test_rate_is_fitted_to_the_vehicles_speed_up():
    clock = VehicleClock()
    feed(clock, rate=10.0, seconds=2.0)
    assert clock.rate == pytest.approx(10.0, rel=1e-6)
    assert clock.wall_seconds(3.0) == pytest.approx(0.3)


def test_fit_ignores_network_jitter_and_late_packets():
    clock = VehicleClock()
    feed(clock, rate=4.0, seconds=2.0, jitter=0.003)
    assert clock.rate == pytest.approx(4.0, rel=0.02)


def test_time_stays_continuous_and_non_decreasing_when_the_rate_changes():
    clock = VehicleClock(initial_rate=1.0)
    before = clock.now()
    feed(clock, rate=20.0, seconds=1.0)
    after = clock.now()
    assert 0.0 <= after - before < 0.05  # re-anchored, no jump to the vehicles' boot time
    time.sleep(0.02)
    assert clock.now() - after == pytest.approx(20.0 * 0.02, rel=0.5)


def test_a_rebooted_vehicle_starts_its_samples_afresh():
    clock = VehicleClock()
    t0 = time.monotonic()
    for k in range(100):
        clock.observe(1, 500.0 + 2.0 * 0.01 * k, t0 + 0.01 * k)
    for k in range(100, 200):  # boot time restarts at 0
        clock.observe(1, 2.0 * 0.01 * (k - 100), t0 + 0.01 * k)
    assert clock.rate == pytest.approx(2.0, rel=1e-6)


def test_wall_clock_runs_at_rate_one():
    clock = WallClock()
    a = clock.now()
    time.sleep(0.01)
    assert clock.now() - a >= 0.01 and clock.rate == 1.0 and clock.wall_seconds(2.0) == 2.0
