"""Wind in the math (fleet.core.wind, fleet.core.steering, fleet.core.predict): the air-data
triangle, the swarm's estimate, the ground speed a wind allows, steering by course and the
prediction of a turn in wind. Pure math, no I/O."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.core import steering, wind
from fleet.core.predict import advance
from fleet.link.state import StateUpdater, VehicleState


def fly(v_air: float, heading: float, w, psi_dot: float, seconds: float, steps: int = 20000):
    """A unicycle in a steady wind, integrated finely: (position, heading, ground velocity)."""
    p, h, dt = np.zeros(2), heading, seconds / steps
    w = np.asarray(w, dtype=float)
    for _ in range(steps):
        mid = h + 0.5 * psi_dot * dt
        p = p + (v_air * np.array([math.cos(mid), math.sin(mid)]) + w) * dt
        h += psi_dot * dt
    return p, h, v_air * np.array([math.cos(h), math.sin(h)]) + w


@settings(deadline=None)
@given(st.floats(10.0, 25.0), st.floats(-math.pi, math.pi), st.floats(-8.0, 8.0),
       st.floats(-8.0, 8.0), st.floats(-0.5, 0.5), st.floats(0.0, 2.0))
def test_a_turn_in_wind_is_predicted_where_the_unicycle_flies_it(v_air, heading, we, wn, rate,
                                                                   dt):
    w = np.array([we, wn])
    ground = v_air * np.array([[math.cos(heading), math.sin(heading)]]) + w
    p, h, v = advance(np.zeros((1, 2)), ground, np.array([heading]), np.array([rate]),
                      np.array([dt]), w)
    want_p, want_h, want_v = fly(v_air, heading, w, rate, dt)
    np.testing.assert_allclose(p[0], want_p, atol=1e-3)
    np.testing.assert_allclose(v[0], want_v, atol=1e-9 * v_air + 1e-9)
    assert math.remainder(h[0] - want_h, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_the_air_data_triangle_gives_the_wind_and_needs_an_airspeed():
    heading = np.array([0.0, math.pi / 2, 0.3])
    w = np.array([3.0, -4.0])
    v = 15.0 * np.column_stack((np.cos(heading), np.sin(heading))) + w
    got = wind.air_data(v, heading, np.array([15.0, 15.0, np.nan]))
    np.testing.assert_allclose(got[:2], [w, w], atol=1e-12)
    assert np.all(np.isnan(got[2]))


def test_wind_messages_and_the_compass_agree_with_arduplane():
    # ArduPlane: direction = degrees(atan2(-wind.y, -wind.x)) of the NED vector (x north, y east)
    east, north = 6.0, -8.0
    direction = math.degrees(math.atan2(-east, -north))
    s = VehicleState(1)  # the link's reading of a WIND message (fleet.link.state)
    StateUpdater(None).wind(s, direction, 10.0, 1.0)
    np.testing.assert_allclose([s.wind_east, s.wind_north], [east, north], atol=1e-12)
    assert wind.compass_from((east, north)) == pytest.approx(direction % 360)
    assert wind.describe((0.0, -8.0)) == "8.0 m/s from 0 deg"  # blowing south: from the north


@pytest.mark.parametrize(("w", "want"), [
    ((0.0, 0.0), 15.0),
    ((-9.0, 0.0), 6.0),  # headwind along +east
    ((9.0, 0.0), 24.0),  # tailwind
    ((0.0, 8.0), math.sqrt(15.0**2 - 8.0**2)),  # crosswind: crab to hold the line
    ((0.0, 16.0), 0.0),  # a crosswind faster than the aircraft: no line to hold
    ((-16.0, 0.0), 0.0),  # a headwind faster than the aircraft
])
def test_the_ground_speed_a_wind_allows_along_a_line(w, want):
    assert wind.ground_speed((1.0, 0.0), w, 15.0) == pytest.approx(want)


def test_the_swarm_estimate_is_robust_to_one_bad_aircraft_and_smooths_in_time():
    est = wind.WindEstimate(tau=5.0)
    assert not est.known and np.all(est.or_calm() == 0.0)
    good = np.array([[4.0, 1.0], [4.2, 0.9], [3.8, 1.1], [4.0, 1.0]])
    est.update(0.0, np.vstack([good, [[40.0, -30.0]], [[np.nan, np.nan]]]))
    np.testing.assert_allclose(est.vector, [4.0, 1.0], atol=0.21)
    assert est.count == 5 and est.spread < 0.5
    est.update(5.0, np.array([[0.0, 1.0]] * 4))  # the wind drops: one time constant later
    assert est.vector[0] == pytest.approx(4.0 * math.exp(-1.0), abs=0.1)
    mean = est.mean()
    assert mean[0] == pytest.approx(4.0, abs=0.21)  # the estimate held over those 5 s


def test_course_steering_measures_from_the_track_and_asks_the_heading_rate_that_flies_it():
    # Crabbing 30 deg into a crosswind: heading 30 deg left of the track
    v_air, crab = 15.0, math.radians(30.0)
    track = 0.0
    heading = np.array([track + crab])
    w = np.array([0.0, -v_air * math.sin(crab)])
    ground = v_air * np.array([[math.cos(heading[0]), math.sin(heading[0])]]) + w
    assert steering.steered_angles(heading, ground, "course")[0] == pytest.approx(track, abs=1e-12)
    assert steering.steered_angles(heading, ground, "heading")[0] == heading[0]
    chi_dot = 0.2
    psi_dot = steering.heading_rates(np.array([chi_dot]), heading, ground, np.array([v_air]),
                                     "course")[0]
    v_g = float(np.hypot(*ground[0]))
    assert psi_dot == pytest.approx(chi_dot * v_g / (v_air * math.cos(crab)))
    # the course then turns at chi_dot: a short step of the unicycle in wind
    _, _, v = advance(np.zeros((1, 2)), ground, heading, np.array([psi_dot]), np.array([1e-4]), w)
    turned = math.atan2(v[0, 1], v[0, 0]) - track
    assert turned / 1e-4 == pytest.approx(chi_dot, rel=1e-3)


def test_course_steering_falls_back_to_the_heading_when_slow_or_unknown():
    heading = np.array([1.0, 2.0])
    ground = np.array([[0.1, 0.1], [np.nan, np.nan]])
    np.testing.assert_allclose(steering.steered_angles(heading, ground, "course"), heading)
    rates = steering.heading_rates(np.array([0.3, -0.2]), heading, ground, np.array([15.0, 15.0]),
                                   "course")
    np.testing.assert_allclose(rates, [0.3, -0.2])
