"""The curvature-corrected L_hat flown: in fleet sim on the paper's setup with the feed-forward
of omega_d, and live against the fakes over real UDP, with replay's recompute."""

from __future__ import annotations

import json

import numpy as np
import pytest
from e2e_util import MISSIONS, fleet, fleet_run, mission_copy
from fakes_util import free_base_port
from replay_util import replay, ticks

import fleet as api
from fleet.errors import FleetError
from fleet.record import blueprint as bp
from fleet.record.rrd import RrdRecording


@pytest.fixture(scope="module")
def paper():
    return api.load_mission(MISSIONS / "paper-sim.toml")


@pytest.mark.slow
def test_with_the_curvature_term_the_feed_forward_closes_on_the_source(paper):
    # With eq. 4 as it is the feed-forward freezes the formation, and the swarm parks where
    # that formation's L_hat vanishes, a median 0.6 m from the source: 97.7 % of the paper's
    # swarms reached 1 m, and the orbit shrank by 15 % where 30 % was asked.
    runs = {(g, ff): api.simulate(paper, swarms=200, dynamics="unicycle", seed=5,
                                  feed_forward=ff, integrator="rk4", gradient=g)
            .summaries["unicycle"]
            for g, ff in (("paper", "none"), ("curvature", "none"), ("curvature", "estimate"))}
    best, plain = runs["curvature", "estimate"], runs["curvature", "none"]
    assert best["epsilon"]["1"]["reached"] >= 0.995
    assert best["orbit_radius"]["median"] <= 0.7 * plain["orbit_radius"]["median"]
    assert best["epsilon"]["1"]["ratio_median"] <= plain["epsilon"]["1"]["ratio_median"]
    # and against the paper's law with no feed-forward, the baseline of the paper
    paper_none = runs["paper", "none"]
    assert best["orbit_radius"]["median"] <= 0.6 * paper_none["orbit_radius"]["median"]


def test_the_curvature_term_is_refused_with_the_analytic_omega_d(paper, tmp_path):
    with pytest.raises(FleetError, match='gradient .curvature. cannot fly feed-forward "exact"'):
        api.simulate(paper, swarms=3, gradient="curvature", feed_forward="exact")
    proc = fleet("sim", str(MISSIONS / "paper-sim.toml"), "--gradient", "curvature",
                 "--heading", "augmented", "--swarms", "3", "--no-plots", cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert 'heading "augmented"' in proc.stderr


def test_a_mission_of_three_with_the_curvature_term_is_one_line(tmp_path):
    mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / "three.toml",
                           swarm={"count": 3}, control={"gradient": "curvature"})
    proc = fleet("run", str(mission), "--out", str(tmp_path / "runs"), cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert ("three.toml: [control] gradient: 'curvature' fits four unknowns and needs four "
            "vehicles or more, but [swarm] count is 3") in proc.stderr


def test_fleet_sim_names_the_curvature_term(paper, tmp_path):
    proc = fleet("sim", str(MISSIONS / "paper-sim.toml"), "--gradient", "curvature",
                 "--swarms", "5", "--dynamics", "unicycle", "--duration", "20", "--no-plots",
                 "--out", str(tmp_path / "sim"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "L_hat less its curvature term" in proc.stdout
    assert json.loads((tmp_path / "sim" / "summary.json").read_text())["gradient"] == "curvature"


@pytest.mark.e2e
@pytest.mark.slow
def test_the_station_flies_the_curvature_term_and_replay_recomputes_it(tmp_path):
    mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / "curved.toml",
                           control={"gradient": "curvature"})
    run = fleet_run(mission, tmp_path / "runs", "--base-port", str(free_base_port(5)))
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.manifest["summary"]["converged"]
    same = replay(run.folder / "session.tlog", tmp_path / "same.rrd")
    assert same.returncode == 0, same.stderr
    rec = RrdRecording(tmp_path / "same.rrd")
    recorded = ticks(rec, f"{bp.COMMANDED}/recorded").omega
    recomputed = ticks(rec, f"{bp.COMMANDED}/recomputed").omega
    np.testing.assert_allclose(recomputed, recorded, atol=1e-6)  # the mission's own law
    # the same telemetry under eq. 4 as it is commands other turns
    other = replay(run.folder / "session.tlog", tmp_path / "plain.rrd", "--mission",
                   str(MISSIONS / "gaussian-5.toml"))
    assert other.returncode == 0, other.stderr
    what_if = ticks(RrdRecording(tmp_path / "plain.rrd"), f"{bp.COMMANDED}/recomputed").omega
    both = np.isfinite(what_if) & np.isfinite(recorded)
    assert np.mean(np.abs(what_if[both] - recorded[both]) > 1e-4) > 0.2
