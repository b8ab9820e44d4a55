"""fleet.link.geo and fleet.angles: frames and angle conventions between MAVLink (NED) and the
paper (ENU, alpha), and the coordinated turn."""

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from fleet import angles
from fleet.core import seeking
from fleet.link import geo

ORIGIN = (47.397742, 8.545594)
FRAME = geo.LocalFrame(*ORIGIN)
metres = st.floats(-5000, 5000)


def euler_to_quaternion(roll, pitch, yaw):
    """ZYX Euler angles to (w, x, y, z), written out in full as the reference for the link's
    roll-only shortcut."""
    roll, pitch, yaw = np.broadcast_arrays(*(np.asarray(a, float) for a in (roll, pitch, yaw)))
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], axis=-1)


@given(metres, metres)
def test_enu_geodetic_round_trip_is_exact_to_a_micrometre(east, north):
    lat, lon = FRAME.to_geodetic(east, north)
    np.testing.assert_allclose(FRAME.to_enu(lat, lon), [east, north], atol=1e-6)


def test_one_degree_north_is_r_times_pi_over_180_metres():
    east, north = FRAME.to_enu(ORIGIN[0] + 1.0, ORIGIN[1])
    assert math.isclose(north, geo.EARTH_RADIUS * math.pi / 180, rel_tol=1e-12)
    assert abs(east) < 1e-9


def test_east_shrinks_with_the_cosine_of_the_origin_latitude():
    east, _ = FRAME.to_enu(ORIGIN[0], ORIGIN[1] + 1.0)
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
    assert math.isclose(angles.wrap_pi(geo.alpha_to_yaw(alpha) - psi), 0.0, abs_tol=1e-9)


@given(st.floats(-1e3, 1e3))
def test_wrap_pi_lands_in_the_half_open_interval_and_keeps_the_direction(a):
    w = angles.wrap_pi(a)
    assert -math.pi < w <= math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


def test_wrap_pi_leaves_angles_inside_unchanged_and_maps_minus_pi_to_pi():
    inside = np.random.default_rng(1).uniform(-math.pi, math.pi, 10000)
    assert np.array_equal(angles.wrap_pi(inside), inside)
    assert angles.wrap_pi(-math.pi) == math.pi
    assert isinstance(angles.wrap_pi(1.0), float)


def test_the_heading_error_uses_the_same_wrapper():
    alpha = np.array([[3.0, -3.0, 0.5]])
    m_d = np.array([[math.cos(-3.0), math.sin(-3.0)]])
    expected = angles.wrap_pi(alpha - math.atan2(m_d[0, 1], m_d[0, 0]))
    assert np.array_equal(seeking.heading_error(alpha, m_d), expected)


def test_counter_clockwise_turn_is_negative_yaw_rate_and_left_bank():
    omega = 0.2
    r = geo.omega_to_yaw_rate(omega)
    assert r < 0
    assert geo.yaw_rate_to_omega(r) == omega
    phi = angles.bank_for_yaw_rate(r, 20.0, math.radians(45))
    assert phi < 0
    assert math.isclose(phi, math.atan(-0.2 * 20.0 / angles.GRAVITY))


def test_bank_is_clamped_to_the_roll_limit_and_inverts_below_it():
    limit = math.radians(30)
    phi = angles.bank_for_yaw_rate(np.array([-5.0, -0.1, 0.0, 0.1, 5.0]), 25.0, limit)
    assert phi[0] == -limit and phi[-1] == limit and phi[2] == 0.0
    np.testing.assert_allclose(angles.yaw_rate_for_bank(phi[1:4:2], 25.0), [-0.1, 0.1])


@given(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_quaternion_to_euler_inverts_the_euler_quaternion(roll, pitch, yaw):
    q = euler_to_quaternion(roll, pitch, yaw)
    assert math.isclose(float(np.linalg.norm(q)), 1.0, rel_tol=1e-12)
    np.testing.assert_allclose(geo.quaternion_to_euler(q), [roll, pitch, yaw], atol=1e-7)


def test_roll_quaternion_is_the_euler_quaternion_of_a_pure_roll_bit_for_bit():
    roll = np.random.default_rng(3).uniform(-1.2, 1.2, 1000)
    w, x = geo.roll_quaternion(roll)
    q = euler_to_quaternion(roll, 0.0, 0.0)
    assert np.array_equal(w, q[:, 0]) and np.array_equal(x, q[:, 1])
    assert not q[:, 2:].any()
    np.testing.assert_allclose(q[:2], [[math.cos(roll[0] / 2), math.sin(roll[0] / 2), 0, 0],
                                       [math.cos(roll[1] / 2), math.sin(roll[1] / 2), 0, 0]])
