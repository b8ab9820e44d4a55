"""Wind under the sampled law (fleet.sim.sampled) and through drop-outs (fleet.sim.outages):
the air carries the unicycles, and `fleet sim` flies a mission's wind with its noise, filter,
search and outages. Before, it refused: "fleet sim flies wind ... with the continuous law
only"."""

from __future__ import annotations

import math

import numpy as np
import pytest
from e2e_util import MISSIONS

import fleet as api
from fleet.api.studies import experiment_for
from fleet.core.fields import GaussianField
from fleet.core.guidance import GuidanceConfig
from fleet.errors import FleetError
from fleet.sim import dynamics as sim
from fleet.sim.experiment import OUTAGE_ROW
from fleet.sim.outages import Outage, simulate_outages
from fleet.sim.sampled import SampledLaw, simulate_sampled
from fleet.sim.wind import SimWind

FIELD = GaussianField.isotropic(1.0, (800.0, 600.0), 400.0)


def fly(wind, k_gamma: float, seconds: float, steer: str = "course", noise: float = 0.0,
        swarms: int = 6, seed: int = 2):
    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(swarms, 5, 2)) * 40
    head = rng.uniform(-math.pi, math.pi, (swarms, 5))
    dyn = sim.UnicycleDynamics(15.0, k_gamma, 0.65, wind=wind, steer=steer)
    law = SampledLaw(tick=0.1, guidance=GuidanceConfig(noise_std=noise), seed=seed)
    res, _ = simulate_sampled(FIELD, pos, head, dyn, law, seconds, epsilons=(100.0,))
    return pos, res


def test_the_air_carries_each_unicycle_by_its_wind_over_every_tick():
    """Straight flight (no gain): the wind's displacement is added exactly in a steady wind,
    and to 1e-4 of it in one turning at 2 deg/s (each tick's wind at its midpoint)."""
    _, calm = fly(SimWind(), 0.0, 20.0)
    _, steady = fly(SimWind(steady=(3.0, -4.0)), 0.0, 20.0)
    np.testing.assert_allclose(steady.final_positions - calm.final_positions,
                               np.broadcast_to([60.0, -80.0], calm.final_positions.shape),
                               atol=1e-6)
    turning = SimWind(steady=(0.0, -10.0), turn_rate=math.radians(2.0))
    _, veer = fly(turning, 0.0, 20.0)
    a = turning.turn_rate * 20.0  # the integral of R(w t) (0, -10) over 20 s, in closed form
    carried = 10.0 / turning.turn_rate * np.array([1.0 - math.cos(a), -math.sin(a)])
    np.testing.assert_allclose(veer.final_positions - calm.final_positions,
                               np.broadcast_to(carried, calm.final_positions.shape),
                               rtol=1e-4)


@pytest.mark.slow
def test_steering_the_course_makes_good_the_line_under_the_sampled_law():
    wind = SimWind(steady=(4.8, -6.4))  # 8 m/s across the line to the source
    times = {}
    for steer in ("course", "heading"):
        pos, res = fly(wind, 0.5, 200.0, steer=steer, noise=0.01, swarms=30, seed=1)
        assert np.all(np.isfinite(res.stats.first_time)), steer
        times[steer] = np.median(res.stats.first_time)
    bound = np.median(res.stats.d0 - 100.0) / math.sqrt(15.0**2 - 8.0**2)
    assert times["course"] < 1.15 * bound < times["heading"], (times, bound)


@pytest.mark.slow
def test_fleet_sim_flies_the_windy_mission_with_sensor_noise():
    """missions/windy.toml (8 m/s across, 2 m/s gusts) with 2 % sensor noise and the
    filter: the sampled law flies it, in the wind (its ground speed bounds the time ratio)."""
    windy = api.load_mission(MISSIONS / "windy.toml").replace(
        {"sim.dynamics": "unicycle", "sensor.noise_std": 0.02, "sim.epsilons": [100.0]})
    out = api.simulate(windy, swarms=20, duration=300.0, filter="kalman")
    reached = out.summaries["unicycle"]["epsilon"]["100"]["reached"]
    assert reached >= 0.9, out.summaries["unicycle"]
    calm = api.simulate(windy.replace({"vehicles.wind": [0.0, 0.0], "vehicles.gust": 0.0}),
                        swarms=20, duration=300.0, filter="kalman")
    moved = np.linalg.norm(out.results["unicycle"].final_positions
                           - calm.results["unicycle"].final_positions, axis=-1)
    assert np.median(moved) > 10.0  # the wind changed the flights


def test_out_of_contact_a_robot_flies_straight_on_and_drifts_with_the_air():
    """A robot out of contact for the whole flight under fleet.sim.outages: its heading held,
    the steady wind carries it 20 s x (3, -4) m/s (RK4 is exact for a straight line)."""
    rng = np.random.default_rng(5)
    pos, head = rng.normal(size=(4, 5, 2)) * 40, rng.uniform(-math.pi, math.pi, (4, 5))
    dyn = sim.UnicycleDynamics(15.0, 0.5, 0.65, wind=SimWind(steady=(3.0, -4.0)))
    res = simulate_outages(FIELD, pos, head, dyn, 20.0, [Outage(4, 0.0)], dt=0.05)
    straight = pos[:, 4] + 15.0 * 20.0 * np.stack([np.cos(head[:, 4]), np.sin(head[:, 4])], -1)
    np.testing.assert_allclose(res.final_positions[:, 4], straight + [60.0, -80.0], atol=1e-6)
    np.testing.assert_allclose(res.final_headings[:, 4], head[:, 4], atol=1e-12)


@pytest.mark.slow
def test_fleet_sim_flies_drop_outs_in_the_windy_mission():
    """Robot 2 of every swarm out of contact from 20 s to 60 s in missions/windy.toml's 8 m/s
    crosswind (its gusts left out, for time): the others seek on in the wind and it rejoins
    (before: refused, no wind with drop-outs)."""
    windy = api.load_mission(MISSIONS / "windy.toml").replace(
        {"sim.dynamics": "unicycle", "sim.epsilons": [100.0], "vehicles.gust": 0.0})
    out = api.simulate(windy, swarms=10, duration=150.0, dt=0.1, integrator="rk4",
                       outages=(Outage(1, 20.0, 60.0),))
    dropped = out.summaries[OUTAGE_ROW]["epsilon"]["100"]
    assert dropped["reached"] >= 0.9, dropped
    assert dropped["ratio_median"] < 1.5, dropped  # against the ground speed the wind leaves


def test_a_feed_forward_in_wind_is_refused_in_one_line():
    """The unicycles fly wind with the wrapped delta and no feed-forward: a windy mission
    asking for the estimate is a FleetError naming both, not a traceback."""
    windy = api.load_mission(MISSIONS / "windy.toml").replace(
        {"control.feed_forward": "estimate", "sensor.noise_std": 0.02})
    with pytest.raises(FleetError, match="no feed-forward, not heading 'wrapped' with "
                                         "feed_forward 'estimate'"):
        experiment_for(windy)
