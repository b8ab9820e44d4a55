"""The paper's facts about the ascending direction, checked on random cases."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fleet.core import seeking
from fleet.core.fields import GaussianField, QuadraticField

coords = st.floats(-30, 30, allow_nan=False)
swarm = arrays(np.float64, st.tuples(st.integers(3, 9), st.just(2)), elements=coords)


def gaussian(std=10.0):
    return GaussianField.isotropic(peak=1.0, centre=(0.0, 0.0), std=std)


@settings(max_examples=200, deadline=None)
@given(swarm, st.floats(1.0, 30.0))
def test_exact_direction_ascends_for_non_degenerate_geometry(positions, std):
    field = gaussian(std)
    grad = field.gradient(seeking.centroid(positions))
    assume(seeking.degeneracy(positions) > 1e-3 and np.linalg.norm(grad) > 1e-9)
    L = seeking.exact_ascending_direction(positions, grad)
    assert grad @ L > 0


@settings(max_examples=200, deadline=None)
@given(swarm, st.sampled_from(["gaussian", "quadratic"]))
def test_l_hat_is_within_m_d_of_l(positions, kind):
    """Prop. 2.3: |L_hat - L| <= M D with |H| <= 2M, plus what float rounding of the readings
    adds: sigma(r_i) carries an error of ~eps |sigma|, which L_hat divides by D."""
    if kind == "gaussian":
        field = gaussian(8.0)
    else:
        field = QuadraticField(5.0, (1.0, -2.0), ((0.02, 0.005), (0.005, 0.01)))
    rc = seeking.centroid(positions)
    x = positions - rc
    d = np.linalg.norm(x, axis=1).max()
    values = field.value(positions)
    l_hat = seeking.ascending_direction(positions, values)
    l_exact = seeking.exact_ascending_direction(positions, field.gradient(rc))
    m = field.hessian_bound / 2
    rounding = 8 * np.finfo(float).eps * np.abs(values).max() / d if d > 0 else 0.0
    assert np.linalg.norm(l_hat - l_exact) <= m * d * (1 + 1e-9) + 1e-12 + rounding


@settings(max_examples=100, deadline=None)
@given(st.integers(3, 12), st.floats(0.1, 20.0), coords, coords, st.floats(0, 2 * np.pi))
def test_evenly_spaced_circle_gives_half_the_gradient(n, radius, cx, cy, phase):
    """Remark 2.4."""
    t = phase + 2 * np.pi * np.arange(n) / n
    positions = np.stack([cx + radius * np.cos(t), cy + radius * np.sin(t)], axis=-1)
    grad = gaussian().gradient(np.array([cx, cy]))
    L = seeking.exact_ascending_direction(positions, grad)
    np.testing.assert_allclose(L, grad / 2, atol=1e-12)
    assert np.isclose(seeking.degeneracy(positions), 1 / np.sqrt(2))


def test_batch_of_swarms_matches_one_by_one():
    rng = np.random.default_rng(1)
    positions = rng.normal(size=(7, 5, 2)) * 4 + 6
    headings = rng.uniform(-np.pi, np.pi, (7, 5))
    values = gaussian().value(positions)
    l_hat, m_d, valid, delta, omega = seeking.step_command(positions, headings, values, 1.5)
    for s in range(7):
        one = seeking.step_command(positions[s], headings[s], values[s], 1.5)
        np.testing.assert_allclose(l_hat[s], one[0])
        np.testing.assert_allclose(omega[s], one[4])
    assert valid.all() and np.allclose(np.linalg.norm(m_d, axis=-1), 1)


def test_heading_error_sign_turns_robot_toward_m_d():
    m_d = np.array([0.0, 1.0])  # North
    alpha = np.array([np.pi / 2 + 0.3, np.pi / 2 - 0.3, -np.pi / 2])
    delta = seeking.heading_error(alpha, m_d)
    np.testing.assert_allclose(delta, [0.3, -0.3, np.pi])
    omega = seeking.turn_rate(delta, k_gamma=2.0, max_rate=0.5)
    # Counter-clockwise of North turns clockwise (omega < 0), and saturates.
    np.testing.assert_allclose(omega, [-0.5, 0.5, -0.5])


def test_degenerate_cases_are_defined_not_nan():
    one = np.array([[3.0, 4.0]])
    same = np.array([[1.0, 1.0]] * 4)
    two = np.array([[0.0, 0.0], [2.0, 0.0]])
    line = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    for p in (one, same, two, line):
        v = gaussian().value(p)
        l_hat = seeking.ascending_direction(p, v)
        assert np.all(np.isfinite(l_hat))
        assert seeking.degeneracy(p) < 1e-9
    assert np.allclose(seeking.ascending_direction(one, [1.0]), 0)
    assert np.allclose(seeking.ascending_direction(same, np.ones(4)), 0)


def test_zero_l_hat_keeps_previous_direction():
    previous = np.array([0.0, -1.0])
    m_d, valid = seeking.guiding_direction(np.zeros(2), previous)
    assert not valid and np.allclose(m_d, previous)
    m_d, valid = seeking.guiding_direction(np.zeros(2))
    assert not valid and np.allclose(m_d, [1.0, 0.0])
    # Symmetric readings of a circle centred on the source give L_hat = 0 too.
    t = 2 * np.pi * np.arange(6) / 6
    ring = 5 * np.stack([np.cos(t), np.sin(t)], -1)
    l_hat = seeking.ascending_direction(ring, gaussian().value(ring))
    assert np.linalg.norm(l_hat) < 1e-12
    assert not seeking.guiding_direction(l_hat, previous)[1]


def test_weak_field_far_from_the_source_still_steers():
    """Readings of 1e-20 cancel nowhere: the relative test keeps the direction valid."""
    far = np.array([[80.0, 0.0], [82.0, 1.0], [81.0, -2.0], [79.0, 1.5]])
    values = gaussian(std=5.0).value(far)
    assert values.max() < 1e-40
    l_hat = seeking.ascending_direction(far, values)
    m_d, valid = seeking.guiding_direction(l_hat, scale=seeking.reading_scale(far, values))
    assert valid and m_d[0] < -0.5  # an ascending direction: toward the source at the origin


@pytest.mark.parametrize("gradient", seeking.GRADIENTS)
def test_swarm_step_is_the_centroid_degeneracy_and_step_command_of_the_same_robots(gradient):
    rng = np.random.default_rng(5)
    for n in (1, 2, 3, 7, 200):
        positions = rng.normal(size=(n, 2)) * 50 + 1000
        headings, values = rng.uniform(-np.pi, np.pi, n), rng.normal(size=n)
        got = seeking.swarm_step(positions, headings, values, 0.5, 0.6, np.array([0.0, 1.0]),
                                 gradient)
        want = (seeking.centroid(positions), seeking.degeneracy(positions),
                *seeking.step_command(positions, headings, values, 0.5, 0.6,
                                      np.array([0.0, 1.0]), gradient))
        for a, b in zip(got, want, strict=True):
            assert np.array_equal(a, b)
