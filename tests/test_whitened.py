"""The ascending direction whitened by the formation's shape (fleet.core.gradients.whitened_offsets,
[control] gradient = "whitened"): along the gradient for an elongated swarm, eq. 4 itself for a
round or a collinear one. Pure math."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fleet.core import seeking


def angle(a, b) -> float:
    return abs(math.degrees(math.remainder(math.atan2(a[1], a[0]) - math.atan2(b[1], b[0]),
                                           2 * math.pi)))


def test_a_round_formation_is_eq_4_itself():
    square = 50.0 * np.array([[1, 0], [0, 1], [-1, 0], [0, -1.0]]) + [300.0, -40.0]
    values = square @ np.array([0.3, 1.0]) + 0.001 * np.sum(square**2, axis=1)
    np.testing.assert_allclose(
        seeking.ascending_direction(square, values, gradient="whitened"),
        seeking.ascending_direction(square, values), rtol=1e-12)


@settings(deadline=None)
@given(st.integers(0, 10_000), st.floats(2.0, 6.0), st.floats(-math.pi, math.pi))
def test_an_elongated_formation_flies_along_the_gradient(seed, stretch, bearing):
    rng = np.random.default_rng(seed)
    positions = rng.normal(size=(6, 2)) * [stretch * 20.0, 20.0]
    g = np.array([math.cos(bearing), math.sin(bearing)])
    values = positions @ g  # a linear field: eq. 4 reads C g / (N D^2)
    paper = seeking.ascending_direction(positions, values)
    whitened = seeking.ascending_direction(positions, values, gradient="whitened")
    assert angle(whitened, g) <= angle(paper, g) + 1e-9
    assert whitened @ g > 0  # still an ascent
    c = positions - positions.mean(axis=0)
    eig = np.linalg.eigvalsh(c.T @ c)
    if eig[0] / eig[1] > 0.2:  # not too thin for the ridge: within its residual lean of g,
        assert angle(whitened, g) < 6.5  # 5.8 deg at most for eigenvalues 1 : 0.2


def test_a_collinear_swarm_stays_as_eq_4_has_it_and_absent_robots_are_left_out():
    line = np.array([[0.0, 0.0], [30.0, 30.0], [60.0, 60.0], [90.0, 90.0]])
    values = line @ np.array([1.0, -0.2])
    w, p = (seeking.ascending_direction(line, values, gradient=k) for k in ("whitened", "paper"))
    assert angle(w, p) == pytest.approx(0.0, abs=1e-9)
    positions = np.vstack([line[:3], [[10.0, -40.0]], [[1e6, 1e6]]])
    values = positions @ np.array([1.0, -0.2])
    weights = np.array([1.0, 1.0, 1.0, 1.0, 0.0])
    np.testing.assert_allclose(
        seeking.ascending_direction(positions, values, weights, gradient="whitened"),
        seeking.ascending_direction(positions[:4], values[:4], gradient="whitened"), rtol=1e-9)


@settings(deadline=None)
@given(st.integers(0, 10_000), st.floats(-math.pi, math.pi), st.integers(5, 9))
def test_with_the_curvature_term_out_it_is_along_the_gradient_where_whitening_alone_parks(
        seed, bearing, n):
    """An isotropic quadratic field: eq. 4 reads C g / (N D^2) plus the third-moment term that
    parks a swarm short of the source, and whitening alone stretches that term too. With the
    curvature term fitted out first ("whitened-curvature"), L_hat is s (C + r I)^-1 C g, along
    g up to the whitening's ridge."""
    rng = np.random.default_rng(seed)
    positions = rng.normal(size=(n, 2)) * [60.0, 20.0] + [200.0, 50.0]
    x = positions - positions.mean(axis=0)
    g = 0.01 * np.array([math.cos(bearing), math.sin(bearing)])
    values = 1.0 + x @ g - 0.5 * 2e-4 * np.sum(x**2, axis=1)
    c = x.T @ x
    ridge = 0.05 * np.trace(c)
    want = np.linalg.solve(c + ridge * np.eye(2), c @ g)
    both = seeking.ascending_direction(positions, values, gradient="whitened-curvature")
    whitened = seeking.ascending_direction(positions, values, gradient="whitened")
    assume(angle(whitened, want) > 2.0)  # a curvature term to take out
    assert angle(both, want) < 0.2 * angle(whitened, want)
