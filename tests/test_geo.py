"""fleet.geo: frames and angle conventions between MAVLink (NED) and the paper (ENU, alpha)."""

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from fleet.link import geo

ORIGIN = (47.397742, 8.545594)
metres = st.floats(-5000, 5000)


@given(metres, metres)
def test_enu_geodetic_round_trip_is_exact_to_a_micrometre(east, north):
    lat, lon = geo.enu_to_geodetic(np.array([east, north]), ORIGIN)
    back = geo.geodetic_to_enu(lat, lon, ORIGIN)
    np.testing.assert_allclose(back, [east, north], atol=1e-6)


@given(metres, metres)
def test_local_frame_agrees_with_the_functions(east, north):
    frame = geo.LocalFrame(*ORIGIN)
    lat, lon = frame.to_geodetic(east, north)
    np.testing.assert_allclose(geo.geodetic_to_enu(lat, lon, ORIGIN), [east, north], atol=1e-6)
    np.testing.assert_allclose(frame.to_enu(lat, lon), [east, north], atol=1e-6)


def test_one_degree_north_is_r_times_pi_over_180_metres():
    east, north = geo.geodetic_to_enu(ORIGIN[0] + 1.0, ORIGIN[1], ORIGIN)
    assert math.isclose(north, geo.EARTH_RADIUS * math.pi / 180, rel_tol=1e-12)
    assert abs(east) < 1e-9


def test_east_shrinks_with_the_cosine_of_the_origin_latitude():
    east, _ = geo.geodetic_to_enu(ORIGIN[0], ORIGIN[1] + 1.0, ORIGIN)
    expected = geo.EARTH_RADIUS * math.pi / 180 * math.cos(math.radians(ORIGIN[0]))
    assert math.isclose(east, expected, rel_tol=1e-12)


def test_heading_north_is_alpha_half_pi_and_east_is_zero():
    assert math.isclose(geo.yaw_to_alpha(0.0), math.pi / 2)
    assert math.isclose(geo.yaw_to_alpha(math.pi / 2), 0.0, abs_tol=1e-12)
    assert math.isclose(abs(geo.yaw_to_alpha(math.pi)), math.pi / 2)
    assert geo.yaw_to_alpha(math.pi) < 0  # South
    assert math.isclose(geo.yaw_to_alpha(3 * math.pi / 2), math.pi)  # West, wrapped to +pi


@given(st.floats(-10, 10))
def test_yaw_and_alpha_round_trip_within_a_turn(psi):
    alpha = geo.yaw_to_alpha(psi)
    assert -math.pi < alpha <= math.pi
    assert math.isclose(geo.wrap_pi(geo.alpha_to_yaw(alpha) - psi), 0.0, abs_tol=1e-9)


def test_counter_clockwise_turn_is_negative_yaw_rate_and_left_bank():
    omega = 0.2
    r = geo.omega_to_yaw_rate(omega)
    assert r < 0
    assert geo.yaw_rate_to_omega(r) == omega
    phi = geo.bank_for_yaw_rate(r, 20.0, math.radians(45))
    assert phi < 0
    assert math.isclose(phi, math.atan(-0.2 * 20.0 / geo.GRAVITY))


def test_bank_is_clamped_to_the_roll_limit_and_inverts_below_it():
    limit = math.radians(30)
    phi = geo.bank_for_yaw_rate(np.array([-5.0, -0.1, 0.0, 0.1, 5.0]), 25.0, limit)
    assert phi[0] == -limit and phi[-1] == limit and phi[2] == 0.0
    np.testing.assert_allclose(geo.yaw_rate_for_bank(phi[1:4:2], 25.0), [-0.1, 0.1])


@given(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_quaternion_is_unit_and_inverts_to_the_euler_angles(roll, pitch, yaw):
    q = geo.euler_to_quaternion(roll, pitch, yaw)
    assert math.isclose(float(np.linalg.norm(q)), 1.0, rel_tol=1e-12)
    np.testing.assert_allclose(geo.quaternion_to_euler(q), [roll, pitch, yaw], atol=1e-7)


def test_roll_only_quaternion_matches_mavlink_order_w_x_y_z():
    q = geo.euler_to_quaternion(np.array([0.5, -0.5]), 0.0, 0.0)
    np.testing.assert_allclose(q, [[math.cos(0.25), math.sin(0.25), 0, 0],
                                   [math.cos(0.25), -math.sin(0.25), 0, 0]], atol=1e-15)


def test_ned_velocity_becomes_east_north():
    np.testing.assert_allclose(geo.ned_to_enu(3.0, 4.0), [4.0, 3.0])


def test_roll_quaternion_is_the_euler_quaternion_of_a_pure_roll_bit_for_bit():
    roll = np.random.default_rng(3).uniform(-1.2, 1.2, 1000)
    w, x = geo.roll_quaternion(roll)
    q = geo.euler_to_quaternion(roll, 0.0, 0.0)
    assert np.array_equal(w, q[:, 0]) and np.array_equal(x, q[:, 1])
    assert not q[:, 2:].any()
