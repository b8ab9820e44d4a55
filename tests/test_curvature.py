"""L_hat less its curvature term ([control] gradient = "curvature"): pure math, no I/O.

Eq. 4 reads C grad(sigma) / (N D^2) plus a sum of the field's curvature over the formation's
third moments, which does not vanish at the source: a frozen formation parks where the two
cancel. The corrected estimate fits the isotropic part of the curvature and takes it out."""

from __future__ import annotations

import numpy as np
import pytest

from fleet.core import feedforward, fields, seeking


def formations(count: int, n: int = 5, seed: int = 1, centre=(3.0, -2.0)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(count, n, 2)) * 1.5 + np.asarray(centre)


def quadratic(g=(0.3, -0.1), h=0.02):
    g = np.asarray(g)

    def value(r):
        return 2.0 + r @ g - h * np.einsum("...i,...i->...", r, r) / 2

    def gradient(r):
        return g - h * r

    return value, gradient


def test_on_an_isotropic_quadratic_it_is_the_exact_ascending_direction():
    value, gradient = quadratic()
    pos = formations(200)
    exact = seeking.exact_ascending_direction(pos, gradient(seeking.centroid(pos)))
    paper = seeking.ascending_direction(pos, value(pos))
    mine = seeking.ascending_direction(pos, value(pos), gradient="curvature")
    err_paper = np.linalg.norm(paper - exact, axis=-1)
    err_mine = np.linalg.norm(mine - exact, axis=-1)
    assert np.median(err_paper) > 1e-3 * np.median(np.linalg.norm(exact, axis=-1))
    assert np.median(err_mine) < 0.05 * np.median(err_paper)  # the ridge leaves a little


def test_at_a_gaussian_peak_it_nearly_vanishes_where_eq_4_does_not():
    field = fields.GaussianField(peak=1.0, centre=(0.0, 0.0))  # std 10 m, the paper's
    pos = formations(200, centre=(0.0, 0.0))
    pos = pos - seeking.centroid(pos)[:, None, :]  # every centroid on the source
    paper = np.linalg.norm(seeking.ascending_direction(pos, field.value(pos)), axis=-1)
    mine = np.linalg.norm(seeking.ascending_direction(pos, field.value(pos),
                                                      gradient="curvature"), axis=-1)
    assert np.median(mine) < 0.05 * np.median(paper)


@pytest.mark.parametrize("pos", [
    np.stack([2 * np.cos(t) + 1.0, 2 * np.sin(t)], axis=-1)[None]
    for t in [np.linspace(0, 2 * np.pi, 6)[:5] + 0.3]
] + [formations(3, n=3), np.array([[[0.0, 0.0], [1.0, 0.0], [2.5, 0.0], [4.0, 0.0]]])],
    ids=["on a circle", "three robots", "collinear"])
def test_where_curvature_cannot_be_told_from_the_gradient_it_is_eq_4(pos):
    value, _ = quadratic()
    np.testing.assert_allclose(seeking.ascending_direction(pos, value(pos), gradient="curvature"),
                               seeking.ascending_direction(pos, value(pos)), atol=1e-12)


def test_its_weights_sum_to_zero_and_absent_robots_leave_the_sums():
    value, _ = quadratic()
    pos = formations(20, n=6)
    a = seeking.reading_weights(pos, gradient="curvature")
    np.testing.assert_allclose(a.sum(axis=-2), 0.0, atol=1e-12)
    v = value(pos)
    np.testing.assert_allclose(seeking.ascending_direction(pos, v + 7.0, gradient="curvature"),
                               seeking.ascending_direction(pos, v, gradient="curvature"),
                               atol=1e-12)
    weights = np.array([1, 1, 0, 1, 1, 1.0])
    keep = weights > 0
    np.testing.assert_allclose(
        seeking.ascending_direction(pos, v, weights, gradient="curvature"),
        seeking.ascending_direction(pos[:, keep], v[:, keep], gradient="curvature"), atol=1e-12)


def test_the_noise_level_is_the_spread_of_the_estimate_under_reading_noise():
    value, _ = quadratic()
    pos = formations(1)[0]
    rng = np.random.default_rng(3)
    std = 0.05
    draws = np.array([seeking.ascending_direction(pos, value(pos) + rng.normal(0, std, 5),
                                                  gradient="curvature") for _ in range(4000)])
    spread = np.sqrt(np.sum(np.var(draws, axis=0)))
    level = feedforward.noise_level(std, pos, "curvature")
    assert level == pytest.approx(spread, rel=0.05)
    assert level > feedforward.noise_level(std, pos)  # fitting one more unknown costs noise


def test_an_unknown_gradient_is_refused():
    with pytest.raises(ValueError, match="gradient must be one of"):
        seeking.reading_weights(formations(1), gradient="quadratic")
