"""Wind in `fleet sim` (fleet.sim.wind): the gusts' statistics, a turning wind, and unicycles that
steer the ground track in it. Pure math, no I/O."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleet.core.fields import GaussianField
from fleet.sim import dynamics as sim
from fleet.sim.wind import SimWind

FIELD = GaussianField.isotropic(1.0, (800.0, 600.0), 400.0)


def test_gusts_have_the_fakes_spread_and_time_constant():
    w = SimWind(gust=2.0, tau=5.0, seed=4)
    shape = (400, 10)
    a, b = w.at(np.full(400, 30.0), shape), w.at(np.full(400, 35.0), shape)
    assert np.std(a.reshape(-1, 2), axis=0) == pytest.approx([2.0, 2.0], rel=0.05)
    for k in range(2):  # exp(-lag / tau) at one time constant
        assert np.corrcoef(a[..., k].ravel(), b[..., k].ravel())[0, 1] == pytest.approx(
            math.exp(-1.0), abs=0.05)
    np.testing.assert_array_equal(w.at(np.full(400, 30.0), shape), a)  # a function of time


def test_a_turning_wind_turns_and_a_calm_one_changes_nothing():
    w = SimWind(steady=(0.0, -10.0), turn_rate=math.radians(2.0))
    np.testing.assert_allclose(w.mean(45.0), [10.0, 0.0], atol=1e-9)  # a quarter turn CCW
    rng = np.random.default_rng(2)
    pos, head = rng.normal(size=(8, 5, 2)) * 50, rng.uniform(-math.pi, math.pi, (8, 5))
    still = sim.simulate(FIELD, pos, sim.UnicycleDynamics(15.0, 0.5, 0.65), 40.0, head, dt=0.05)
    calm = sim.simulate(FIELD, pos, sim.UnicycleDynamics(15.0, 0.5, 0.65, wind=SimWind()), 40.0,
                        head, dt=0.05)
    np.testing.assert_allclose(calm.final_positions, still.final_positions, atol=1e-6)


def test_steering_the_course_makes_good_the_line_in_a_crosswind():
    rng = np.random.default_rng(1)
    pos, head = rng.normal(size=(40, 5, 2)) * 50, rng.uniform(-math.pi, math.pi, (40, 5))
    wind = SimWind(steady=(4.8, -6.4))  # 8 m/s across the line to the source
    times = {}
    for steer in ("course", "heading"):
        dyn = sim.UnicycleDynamics(15.0, 0.5, 0.65, wind=wind, steer=steer, gradient="whitened")
        res = sim.simulate(FIELD, pos, dyn, 200.0, head, dt=0.05, epsilons=(100.0,))
        assert np.all(np.isfinite(res.stats.first_time))
        times[steer] = np.median(res.stats.first_time)
    bound = np.median(res.stats.d0 - 100.0) / math.sqrt(15.0**2 - 8.0**2)
    assert times["course"] < 1.1 * bound < times["heading"]


def test_the_crosswind_fit_takes_the_winds_axis_and_is_eq_4_in_a_calm():
    """gradient "crosswind" in fleet sim: the unicycles' L_hat fits the curvature across the
    steady wind (its mean at each instant, as the station's smoothed estimate); without wind
    it is eq. 4, so the flight is the paper's."""
    rng = np.random.default_rng(3)
    pos, head = rng.normal(size=(6, 5, 2)) * 40, rng.uniform(-math.pi, math.pi, (6, 5))

    def fly(wind, gradient):
        dyn = sim.UnicycleDynamics(15.0, 0.5, 0.65, wind=wind, gradient=gradient)
        return sim.simulate(FIELD, pos, dyn, 30.0, head, dt=0.05).final_positions

    calm = SimWind()
    np.testing.assert_allclose(fly(calm, "crosswind"), fly(calm, "paper"), atol=1e-6)
    windy = SimWind(steady=(-4.0, -3.0))
    moved = np.linalg.norm(fly(windy, "crosswind") - fly(windy, "paper"), axis=-1)
    assert np.max(moved) > 1.0  # the fit changed the flight
