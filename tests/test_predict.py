"""Prediction between reports (fleet.core.predict): the unicycle carried forward, and the error
of each new report against the prediction from the one before. Pure math, no I/O."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.core.predict import PredictionError, advance, carried, report_ages


def circle(t, speed, omega, start=(0.0, 0.0), course=0.0):
    """Exact position and course on a circle flown at `speed` turning at `omega` from `start`."""
    r = speed / omega
    c = course + omega * t
    x = start[0] + r * (math.sin(c) - math.sin(course))
    y = start[1] - r * (math.cos(c) - math.cos(course))
    return np.array([x, y]), c


@settings(deadline=None)  # a loaded machine is no failure
@given(st.floats(5.0, 30.0), st.floats(-0.8, 0.8).filter(lambda w: abs(w) > 1e-3),
       st.floats(0.0, 3.0), st.floats(-math.pi, math.pi))
def test_advance_lands_on_the_circle_the_unicycle_flies(speed, omega, dt, course):
    v = speed * np.array([[math.cos(course), math.sin(course)]])
    p, h, _ = advance(np.zeros((1, 2)), v, np.array([course]), np.array([omega]), np.array([dt]))
    want, c = circle(dt, speed, omega, course=course)
    np.testing.assert_allclose(p[0], want, atol=1e-9 * max(1.0, speed * dt))
    assert math.remainder(h[0] - c, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_straight_flight_and_no_time_stay_on_the_line():
    v = np.array([[10.0, 0.0], [0.0, -5.0]])
    p, h, _ = advance(np.zeros((2, 2)), v, np.array([0.0, -math.pi / 2]), np.zeros(2),
                   np.array([2.0, 0.0]))
    np.testing.assert_allclose(p, [[20.0, 0.0], [0.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(h, [0.0, -math.pi / 2])


def test_a_vehicle_without_velocity_or_age_stays_where_it_was_reported():
    p, h, _ = advance(np.array([[3.0, 4.0]]), np.full((1, 2), np.nan), np.array([0.5]),
                   np.array([0.3]), np.array([np.nan]))
    np.testing.assert_allclose(p, [[3.0, 4.0]])
    assert h[0] == pytest.approx(0.5)


def test_ages_are_tlog_microseconds_scaled_by_the_clock_and_held_to_the_horizon():
    stamps = np.array([1_000_000, 1_900_000, 0, 1_999_000], dtype=np.int64)
    age = report_ages(stamps, 2_000_000, 2.0, horizon=1.5)
    np.testing.assert_allclose(age[[0, 1, 3]], [1.5, 0.2, 0.002])  # 2 s held to 1.5
    assert np.isnan(age[2])  # no report yet


def test_carried_moves_each_report_by_its_own_age():
    p, _, _ = carried(np.zeros((2, 2)), np.array([[10.0, 0.0], [10.0, 0.0]]), np.zeros(2),
                   np.zeros(2), np.array([1_900_000, 1_950_000]), 2_000_000, 1.0, 3.0)
    np.testing.assert_allclose(p[:, 0], [1.0, 0.5])


def test_the_error_is_zero_for_reports_that_follow_the_model_and_counts_a_turn_it_missed():
    speed, omega = 15.0, 0.3
    pe = PredictionError(horizon=3.0)
    ids = np.array([4, 9])
    for k, t in enumerate((10.0, 10.2, 10.4)):
        pos, c = circle(t - 10.0, speed, omega)
        vel = speed * np.array([math.cos(c), math.sin(c)])
        # vehicle 9 flies the same circle, but the prediction believes it flies straight
        got, dist, turned = pe.update(ids, np.array([t, t]), np.array([pos, pos]),
                                      np.array([vel, vel]), np.array([c, c]),
                                      np.array([omega, 0.0]))
        if k == 0:
            assert len(got) == 0  # nothing to compare the first report with
            continue
        assert list(got) == [4, 9]
        assert dist[0] == pytest.approx(0.0, abs=1e-9) and turned[0] == pytest.approx(0, abs=1e-12)
        # 0.2 s at 0.3 rad/s: the chord bends 0.5 * 0.3 * 0.2^2 * 15 = 0.09 m off the line
        assert dist[1] == pytest.approx(0.5 * omega * 0.2 ** 2 * speed, rel=0.02)
        assert turned[1] == pytest.approx(omega * 0.2, rel=1e-9)


def test_an_old_report_again_is_not_scored_and_a_long_gap_starts_afresh():
    pe = PredictionError(horizon=1.0)
    one = np.array([1])
    args = (np.zeros((1, 2)), np.array([[10.0, 0.0]]), np.zeros(1), np.zeros(1))
    pe.update(one, np.array([5.0]), *args)
    assert len(pe.update(one, np.array([5.0]), *args)[0]) == 0  # the same report
    assert len(pe.update(one, np.array([7.0]), *args)[0]) == 0  # 2 s later: past the horizon
    got, dist, _ = pe.update(one, np.array([7.5]), np.array([[5.0, 0.0]]), *args[1:])
    assert list(got) == [1] and dist[0] == pytest.approx(0.0, abs=1e-12)
