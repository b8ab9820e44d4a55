"""fleet sim against the paper to the last digit: the wrapped heading error by default, the
augmented form started from delta(0) as eq. 9 says, given initial swarms flown exactly and
compared swarm by swarm with a tight RK45 reference; and the feed-forward of omega_d."""

from __future__ import annotations

import json

import numpy as np
import pytest
from e2e_util import MISSIONS, fleet

import fleet as api
from fleet.errors import FleetError
from fleet.sim import dynamics as sim
from fleet.sim import swarms
from fleet.sim.adaptive import simulate_adaptive


@pytest.fixture(scope="module")
def paper():
    return api.load_mission(MISSIONS / "paper-sim.toml")


def starts(count: int, seed: int = 7):
    return swarms.random_swarms(count, 5, centroid_std=20.0, radius=(0.5, 2.0), seed=seed)


@pytest.mark.slow
def test_fleet_sim_flies_the_wrapped_heading_error_by_default(paper):
    # today's main integrated delta_* = a - theta_d unwrapped from a0 - theta_d(0) in
    # (-2 pi, 2 pi): a quarter of the robots turned the long way; on the paper's own 1000
    # swarms 96.3 % reached 1 m, 98.9 % 2 m, at a median time ratio of 1.12
    assert sim.UnicycleDynamics().heading == "wrapped"
    study = api.simulate(paper, dynamics="unicycle")  # the paper's setup: 1000 swarms, seed 0
    assert study.experiment.heading == "wrapped" and study.experiment.swarms == 1000
    eps = study.summaries["unicycle"]["epsilon"]
    assert eps["1"]["reached"] >= 0.985 and eps["2"]["reached"] >= 0.997, eps
    assert eps["1"]["ratio_median"] <= 1.08, eps


def test_the_augmented_form_starts_from_delta_0_as_eq_9_says(paper):
    pos, head = starts(200)
    head = head + 2 * np.pi * np.where(np.arange(5) % 2, 1.0, -1.0)  # same headings, other turns
    system = sim._System(paper.field_model, sim.UnicycleDynamics(heading="augmented"), pos, head)
    _, alpha, theta = system.state0
    delta = alpha - theta[:, None]
    assert np.all((delta > -np.pi) & (delta <= np.pi))  # delta_*(0) = delta(0)
    np.testing.assert_allclose(np.cos(alpha), np.cos(head))  # the same aircraft, pointing
    np.testing.assert_allclose(np.sin(alpha), np.sin(head))  # the same way


@pytest.mark.slow
def test_given_swarms_fly_exactly_as_given(tmp_path, paper):
    pos, head = starts(40)
    np.savez(tmp_path / "start.npz", positions=pos, headings=head)
    out = tmp_path / "sim"
    proc = fleet("sim", str(MISSIONS / "paper-sim.toml"), "--initial", str(tmp_path / "start.npz"),
                 "--dynamics", "unicycle", "--duration", "120", "--no-plots", "--out", str(out),
                 cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["swarms"] == 40 and summary["initial"].endswith("start.npz")
    direct = api.simulate(paper, initial=(pos, head), dynamics="unicycle", duration=120.0)
    stats = direct.results["unicycle"].stats
    for k, eps in enumerate(("1", "2")):
        mine = summary["per_swarm"]["unicycle"]["time"][eps]
        assert mine == [None if np.isnan(t) else round(float(t), 6)
                        for t in stats.first_time[:, k]]
    assert "swarms from" in proc.stdout


@pytest.mark.slow
def test_the_augmented_form_matches_a_tight_rk45_reference_swarm_by_swarm(paper):
    pos, head = starts(12, seed=3)
    study = api.simulate(paper, initial=(pos, head), dynamics="unicycle", duration=60.0,
                         heading="augmented")
    mine = study.results["unicycle"].stats.first_time
    dyn = sim.UnicycleDynamics(1.0, 1.0, heading="augmented")
    for i in range(12):
        ref = sim.simulate_reference(paper.field_model, pos[i], dyn, 60.0, head[i],
                                     epsilons=(1.0, 2.0), rtol=1e-9, atol=1e-9).first_time[0]
        np.testing.assert_allclose(mine[i], ref, atol=0.01)


@pytest.mark.slow
def test_the_wrapped_form_matches_a_tight_rk45_reference_swarm_by_swarm(tmp_path, paper):
    # today's main flew the wrapped form by RK4 at 0.05 s: a step across a jump of delta at
    # +-pi loses an order, and where robots' delta cross +-pi one after another by the source
    # the outcome hangs on it: swarm 3 here came to 1 m at 41.044 s against solve_ivp's 41.057.
    pos, head = starts(30, seed=3)
    np.savez(tmp_path / "start.npz", positions=pos, headings=head)
    proc = fleet("sim", str(MISSIONS / "paper-sim.toml"), "--initial", str(tmp_path / "start.npz"),
                 "--dynamics", "unicycle", "--duration", "60", "--no-plots", "--out",
                 str(tmp_path / "sim"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "sim" / "summary.json").read_text())
    times = summary["per_swarm"]["unicycle"]["time"]
    mine = np.array([[np.nan if times[e][i] is None else times[e][i] for e in ("1", "2")]
                     for i in range(30)])
    dyn = sim.UnicycleDynamics(1.0, 1.0)
    ref = np.array([sim.simulate_reference(paper.field_model, pos[i], dyn, 60.0, head[i],
                                           epsilons=(1.0, 2.0), rtol=1e-10,
                                           atol=1e-10).first_time[0] for i in range(30)])
    assert np.isfinite(ref).sum() > 50  # most come within both epsilons in the minute
    np.testing.assert_allclose(mine, ref, atol=0.01)  # every swarm; NaN (never) matches NaN
    assert summary["integrator"] == "rk45" and summary["rtol"] == 1e-9


@pytest.mark.slow
def test_rk4_stays_a_choice_and_rk45_refuses_the_sampled_estimate(paper):
    fixed = api.simulate(paper, swarms=20, dynamics="unicycle", duration=60.0, integrator="rk4")
    assert fixed.summary()["integrator"] == "rk4"
    adaptive = api.simulate(paper, swarms=20, dynamics="unicycle", duration=60.0)
    assert adaptive.summary()["integrator"] == "rk45"
    np.testing.assert_allclose(np.nanmedian(fixed.results["unicycle"].stats.first_time),
                               np.nanmedian(adaptive.results["unicycle"].stats.first_time),
                               atol=0.01)
    estimate = api.simulate(paper, swarms=5, dynamics="unicycle", duration=10.0,
                            feed_forward="estimate")
    assert estimate.summary()["integrator"] == "rk4"  # auto: rk4 under a feed-forward
    with pytest.raises(FleetError, match='rk45" cannot fly the feed-forward "estimate"'):
        api.simulate(paper, swarms=5, feed_forward="estimate", integrator="rk45")
    with pytest.raises(FleetError, match='rk45" cannot fly the feed-forward "exact"'):
        api.simulate(paper, swarms=5, feed_forward="exact", integrator="rk45")


def test_rk45_records_every_sample_up_to_an_uneven_end(paper):
    # the last gap (0.05 s here) is shorter than a step may be: one step can pass two record
    # times, and the second was left at the start
    pos, head = starts(6)
    dyn = sim.UnicycleDynamics()
    mine = simulate_adaptive(paper.field_model, pos, dyn, 10.05, head, record=range(2))
    assert mine.times[-1] == pytest.approx(10.05) and mine.times[-2] == pytest.approx(10.0)
    np.testing.assert_allclose(mine.centroids[:, -1], mine.final_positions.mean(axis=1),
                               atol=1e-9)
    np.testing.assert_allclose(mine.positions[:, -1], mine.final_positions[:2], atol=1e-9)
    fixed = sim.simulate(paper.field_model, pos, dyn, 10.05, head, dt=0.01, record=range(2))
    np.testing.assert_allclose(mine.centroids, fixed.centroids, atol=1e-4)
    np.testing.assert_allclose(mine.positions, fixed.positions, atol=1e-4)


@pytest.mark.parametrize("arrays, message", [
    ({"positions": np.zeros((3, 5, 2))}, r"start.npz: no array 'headings'"),
    ({"positions": np.zeros((3, 5)), "headings": np.zeros((3, 5))},
     r"start.npz: positions: expected shape \(S, N, 2\)"),
    ({"positions": np.zeros((3, 5, 2)), "headings": np.zeros((3, 4))},
     r"start.npz: headings: expected shape \(3, 5\)"),
    ({"positions": np.full((3, 5, 2), np.nan), "headings": np.zeros((3, 5))},
     r"start.npz: positions: expected finite numbers"),
])
def test_a_bad_initial_file_is_one_line_naming_the_file_and_the_array(tmp_path, arrays,
                                                                      message):
    import re

    np.savez(tmp_path / "start.npz", **arrays)
    proc = fleet("sim", "--initial", str(tmp_path / "start.npz"), "--no-plots", cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert re.search(message, proc.stderr), proc.stderr


@pytest.mark.slow
def test_an_initial_file_may_bring_its_own_field(tmp_path):
    pos, head = starts(20)
    field = {"kind": "gaussian", "peak": 2.0, "centre": [30.0, -10.0], "std": 12.0}
    np.savez(tmp_path / "start.npz", positions=pos + [30.0, -10.0], headings=head,
             field=json.dumps(field))
    study = api.simulate(None, initial=tmp_path / "start.npz", dynamics="unicycle",
                         duration=60.0)
    assert tuple(study.experiment.field.source) == (30.0, -10.0)
    np.testing.assert_array_equal(study.positions, pos + [30.0, -10.0])


@pytest.mark.slow
def test_feeding_omega_d_forward_tightens_the_orbit_at_the_source(paper):
    runs = {ff: api.simulate(paper, swarms=150, dynamics="unicycle", seed=5, feed_forward=ff,
                             integrator="rk4").summaries["unicycle"]
            for ff in ("none", "estimate", "exact")}
    orbit = {ff: s["orbit_radius"]["median"] for ff, s in runs.items()}
    assert orbit["estimate"] <= 0.92 * orbit["none"] and orbit["exact"] <= 0.92 * orbit["none"]
    ratio = {ff: s["epsilon"]["1"]["ratio_median"] for ff, s in runs.items()}
    assert ratio["estimate"] < ratio["none"] and ratio["exact"] < ratio["none"], ratio
    stays = {ff: s["epsilon"]["1"]["stays"] for ff, s in runs.items()}
    assert stays["estimate"] > 2 * stays["none"], stays  # many more stay within 1 m


def test_the_station_refuses_the_exact_feed_forward(paper):
    from fleet.errors import MissionError
    from fleet.mission.layers import controller_config, link_plan

    with pytest.raises(MissionError, match=r'\[control\] feed_forward: "exact" needs'):
        controller_config(paper.replace({"control.feed_forward": "exact"}))
    # Two turn commands at the rate the link budget carries (fleet.link.budget).
    estimate = paper.replace({"control.feed_forward": "estimate"})
    tau = 2.0 / link_plan(estimate).command_hz
    assert controller_config(estimate).feed_tau == pytest.approx(tau)
    unbudgeted = estimate.replace({"link.budget": 0.0})
    assert controller_config(unbudgeted).feed_tau == pytest.approx(0.2)
