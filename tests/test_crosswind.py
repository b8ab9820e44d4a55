"""The ascending direction less the field's curvature across the wind (fleet.core.gradients,
[control] gradient = "crosswind"): C g for a field that curves across the wind, eq. 4 in a calm,
and along a plume's slope where eq. 4 is turned by its width. Pure math."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fleet.core import gradients, seeking
from fleet.core.plume import PlumeField
from fleet.errors import MissionError
from fleet.mission.check import parse_mission


def angle(a, b) -> float:
    return abs(math.degrees(math.remainder(math.atan2(a[1], a[0]) - math.atan2(b[1], b[0]),
                                           2 * math.pi)))


def test_the_axis_is_across_the_wind_and_none_in_a_calm():
    np.testing.assert_allclose(gradients.crosswind_axis(np.array([3.0, 4.0])), [-0.8, 0.6])
    for calm in (np.zeros(2), np.array([0.3, 0.2]), np.full(2, np.nan), None):
        np.testing.assert_array_equal(gradients.crosswind_axis(calm), np.zeros(2))
    many = gradients.crosswind_axis(np.array([[0.0, -5.0], [0.1, 0.0]]))  # (S, 2)
    np.testing.assert_allclose(many, [[1.0, 0.0], [0.0, 0.0]])


@settings(deadline=None)
@given(st.integers(0, 10_000), st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi),
       st.integers(4, 9))
def test_a_field_curving_across_the_wind_reads_c_g(seed, bearing, wind_from, n):
    """sigma = s + g . x + h (n . x)^2 / 2, n across the wind: eq. 4 reads C g / (N D^2) plus
    a third-moment term; with the curvature fitted across the wind it is C g / (N D^2) again,
    up to the fit's ridge: what is left of the term is the share r / (sum u^2 + r) the
    docstring of curvature_weights gives (r = CURVATURE_RIDGE sum q^2)."""
    rng = np.random.default_rng(seed)
    positions = rng.normal(size=(n, 2)) * 40.0 + [500.0, -200.0]
    x = positions - positions.mean(axis=0)
    g = 0.01 * np.array([math.cos(bearing), math.sin(bearing)])
    wind = 6.0 * np.array([math.cos(wind_from), math.sin(wind_from)])
    across = gradients.crosswind_axis(wind)
    values = 3.0 + x @ g - 0.5 * 4e-4 * (x @ across) ** 2
    d2 = np.max(np.sum(x**2, axis=1))
    exact = (x.T @ x) @ g / (n * d2)
    paper = seeking.ascending_direction(positions, values)
    crosswind = seeking.ascending_direction(positions, values, gradient="crosswind", wind=wind)
    assume(np.linalg.norm(paper - exact) > 0.05 * np.linalg.norm(exact))  # a term to take out
    q = (x @ across) ** 2
    q -= q.mean()
    u = q - x @ np.linalg.solve(x.T @ x, x.T @ q)
    ridge = gradients.CURVATURE_RIDGE * np.sum(q**2)
    left = ridge / (np.sum(u**2) + ridge)
    assert np.linalg.norm(crosswind - exact) <= (left * 1.001 + 1e-9) * np.linalg.norm(
        paper - exact) + 1e-15



def test_in_a_calm_or_before_an_estimate_it_is_eq_4():
    rng = np.random.default_rng(4)
    positions = rng.normal(size=(6, 2)) * 30.0
    values = rng.normal(size=6)
    paper = seeking.ascending_direction(positions, values)
    for wind in (None, np.zeros(2), np.full(2, np.nan)):
        np.testing.assert_allclose(
            seeking.ascending_direction(positions, values, gradient="crosswind", wind=wind),
            paper, rtol=1e-12, atol=1e-15)


def test_under_four_robots_it_is_eq_4():
    positions = np.array([[0.0, 0.0], [40.0, 5.0], [10.0, 30.0]])
    values = np.array([1.0, 2.0, 0.5])
    np.testing.assert_allclose(
        seeking.ascending_direction(positions, values, gradient="crosswind",
                                    wind=np.array([5.0, 1.0])),
        seeking.ascending_direction(positions, values), rtol=1e-12)


def test_swarms_each_take_their_own_wind():
    rng = np.random.default_rng(8)
    positions = rng.normal(size=(3, 5, 2)) * 30.0
    values = rng.normal(size=(3, 5))
    winds = np.array([[5.0, 0.0], [0.0, -4.0], [0.0, 0.0]])
    batch = seeking.ascending_direction(positions, values, gradient="crosswind", wind=winds)
    for k in range(3):
        np.testing.assert_allclose(
            batch[k], seeking.ascending_direction(positions[k], values[k], gradient="crosswind",
                                                  wind=winds[k]), rtol=1e-12, atol=1e-15)


def test_near_a_plume_source_it_is_the_papers_exact_l_where_eq_4_turns_away():
    """Five aircraft, 30 m apart in layers 3 m apart, 150 and 300 m down a class B plume from
    a 50 m source in a 5 m/s wind. The paper's exact L (Prop. 2.3, C g / (N D^2)) leans from
    the gradient toward the formation's long axis, but never by a right angle. Eq. 4 adds the
    plume's curvature across the wind through the formation's third moments: one formation in
    twenty reads more than 60 degrees off L, some turn away from the source. With that
    curvature fitted across the wind, L_hat is L to within a few degrees, and none turns away."""
    wind = np.array([-4.0, -3.0])
    plume = PlumeField(source_at=(800.0, 600.0), rate=1000.0, radius=50.0, stability="B",
                       height=106.0, altitude=106.0, wind=tuple(wind))
    down = wind / np.linalg.norm(wind)
    rng = np.random.default_rng(11)
    off_l, off_g = {"paper": [], "crosswind": []}, {"paper": [], "crosswind": []}
    for distance in (150.0, 300.0):
        centre = np.array([800.0, 600.0]) + down * distance
        truth = plume.gradient(centre[None])[0]
        for _ in range(200):
            x = rng.normal(size=(5, 2)) * 30.0
            x -= x.mean(axis=0)
            exact = (x.T @ x) @ truth
            values = plume.value(centre + x, 100.0 + 3.0 * rng.permutation(5))
            for name in off_l:
                l_hat = seeking.ascending_direction(centre + x, values, gradient=name,
                                                    wind=wind)
                off_l[name].append(angle(l_hat, exact))
                off_g[name].append(angle(l_hat, truth))
    paper, crosswind = np.array(off_l["paper"]), np.array(off_l["crosswind"])
    assert np.percentile(paper, 95) > 60.0 and np.max(off_g["paper"]) > 90.0  # eq. 4 here
    assert np.median(crosswind) < 3.0 and np.percentile(crosswind, 95) < 20.0
    assert np.max(off_g["crosswind"]) < 90.0


def test_a_mission_fitting_the_crosswind_curvature_needs_four_vehicles():
    text = ('name = "m"\n[field]\nkind = "gaussian"\nstd = 10.0\n[swarm]\ncount = 3\n'
            '[control]\ngradient = "crosswind"\n[vehicles]\nwind = [4.0, 0.0]\n')
    with pytest.raises(MissionError, match=r"'crosswind' fits four unknowns.*\[swarm\] count is 3"):
        parse_mission(text, Path("m.toml"))


def test_a_wind_known_in_one_component_only_sets_no_axis():
    np.testing.assert_array_equal(gradients.crosswind_axis(np.array([np.nan, 6.0])), np.zeros(2))
    many = gradients.crosswind_axis(np.array([[np.inf, 1.0], [0.0, 6.0]]))
    np.testing.assert_allclose(many, [[0.0, 0.0], [-1.0, 0.0]])


def test_absent_robots_leave_the_fit():
    """Weights of 0 (absent robots, their positions anything): the fit over the robots present
    is the fit of those robots alone."""
    rng = np.random.default_rng(12)
    positions = rng.normal(size=(7, 2)) * 30.0
    values = rng.normal(size=7)
    weights = np.array([1, 1, 0, 1, 1, 0, 1.0])
    wind = np.array([3.0, -5.0])
    here = weights > 0
    np.testing.assert_allclose(
        seeking.ascending_direction(positions, values, weights, "crosswind", wind),
        seeking.ascending_direction(positions[here], values[here], gradient="crosswind",
                                    wind=wind), rtol=1e-10, atol=1e-15)
