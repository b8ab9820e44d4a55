"""`fleet sim` with noisy sensors (fleet.sim.sampled): the sensor model the live missions have
reaches the simulator, the noise-robust L_hat and the search make the swarms converge where
the raw law does not, and the sampled law without noise is the paper's."""

from __future__ import annotations

import json

import numpy as np
import pytest
from e2e_util import MISSIONS, fleet

import fleet as api

PAPER = MISSIONS / "paper-sim.toml"


def reached(result, eps: str = "1") -> float:
    return result.summaries["unicycle"]["epsilon"][eps]["reached"]


@pytest.fixture(scope="module")
def paper():
    return api.load_mission(PAPER).replace({"sim.dynamics": "unicycle", "sim.swarms": 200})


@pytest.mark.slow
def test_the_missions_sensor_noise_reaches_the_simulator(paper):
    """Before: `fleet sim` flew noise-free readings whatever [sensor] noise_std said."""
    noisy = paper.replace({"sensor.noise_std": 0.05, "sim.swarms": 100, "sim.dt": 0.1})
    clean, loud = api.simulate(paper, swarms=100, dt=0.1), api.simulate(noisy)
    assert reached(clean) >= 0.97
    assert reached(loud) < reached(clean) - 0.05  # 5 % noise on the raw law costs swarms
    again = api.simulate(noisy)  # the noise is seeded: the same run twice
    np.testing.assert_array_equal(again.results["unicycle"].final_positions,
                                  loud.results["unicycle"].final_positions)
    other = api.simulate(noisy.replace({"sensor.seed": 7}))
    assert not np.array_equal(other.results["unicycle"].final_positions,
                              loud.results["unicycle"].final_positions)


@pytest.mark.slow
def test_without_noise_the_sampled_law_flies_as_the_continuous_one(paper):
    short = {"swarms": 30, "duration": 120.0}
    continuous = api.simulate(paper, **short)
    sampled = api.simulate(paper, sampled=True, **short)
    robust = api.simulate(paper, filter="kalman", search="square", **short)
    a = continuous.results["unicycle"].stats.first_time[:, 0]
    b = sampled.results["unicycle"].stats.first_time[:, 0]
    # a command held over 0.1 s lags the continuous law by half a tick: times to 1 m agree to
    # a fraction of a second on a run of tens of seconds
    assert np.nanmedian(np.abs(a - b)) < 0.2
    # without noise the filter is the identity and no search starts
    np.testing.assert_array_equal(robust.results["unicycle"].final_positions,
                                  sampled.results["unicycle"].final_positions)
    assert robust.summaries["unicycle"]["searching"]["mean"] == 0.0


@pytest.mark.slow
def test_the_robust_estimate_and_the_search_converge_at_five_percent_noise(paper):
    noisy = paper.replace({"sensor.noise_std": 0.05})
    raw = api.simulate(noisy)
    robust = api.simulate(noisy, filter="kalman", search="square")
    assert reached(robust) >= 0.95 > reached(raw)
    assert robust.summaries["unicycle"]["searching"]["mean"] > 0  # some had to search


@pytest.mark.slow
def test_heading_noise_on_l_hat(paper):
    turned = api.simulate(paper, swarms=100, heading_noise_deg=10.0)
    plain = api.simulate(paper, swarms=100, sampled=True)
    assert not np.array_equal(turned.results["unicycle"].final_positions,
                              plain.results["unicycle"].final_positions)
    assert reached(turned) >= 0.97  # a bounded bearing error of 10 degrees still converges


@pytest.mark.slow
def test_the_faint_plume_needs_the_search():
    mission = api.load_mission(MISSIONS / "faint-plume.toml").replace({"sim.swarms": 100})
    found = api.simulate(mission)
    drift = api.simulate(mission, search="none")
    assert reached(found, "100") >= 0.95
    assert reached(drift, "100") < 0.7
    orbit = found.summaries["unicycle"]["orbit_radius"]["median"]
    assert orbit < 100 < drift.summaries["unicycle"]["orbit_radius"]["median"]


def test_the_cli_takes_the_noise_and_writes_it_down(tmp_path):
    proc = fleet("sim", str(PAPER), "--swarms", "20", "--dynamics", "unicycle", "--duration",
                 "60", "--noise-std", "0.01", "--heading-noise", "5", "--filter", "kalman",
                 "--search", "square", "--no-plots", "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "reading noise std 0.01" in proc.stdout and "filter kalman" in proc.stdout
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["sampled"] == {"rate_hz": 10.0, "noise_std": 0.01, "heading_noise_deg": 5.0,
                                  "filter": "kalman", "search": "square", "noise_seed": 0,
                                  "estimation": "central", "comms": None}
    bad = fleet("sim", str(PAPER), "--noise-std", "-1", "--no-plots", cwd=tmp_path)
    assert bad.returncode != 0 and "--noise-std must be >= 0, got -1" in bad.stderr
    assert "Traceback" not in bad.stderr
    exact = fleet("sim", str(PAPER), "--noise-std", "0.01", "--feed-forward", "exact",
                  "--no-plots", cwd=tmp_path)
    assert exact.returncode != 0 and "continuous simulator" in exact.stderr


@pytest.mark.slow
def test_compare_flies_the_baselines_and_draws_them(tmp_path):
    proc = fleet("sim", str(PAPER), "--swarms", "20", "--dynamics", "unicycle", "--duration",
                 "60", "--noise-std", "0.02", "--filter", "kalman", "--feed-forward", "estimate",
                 "--compare", "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert {"feedforward.png", "noise.png"} <= set(summary["figures"])
    for name in ("feedforward.png", "noise.png"):
        assert (tmp_path / "o" / name).stat().st_size > 10_000
    rows = summary["compare"]["noise"]
    assert [r["noise_std"] for r in rows] == pytest.approx(
        [0.0, 0.0, 0.005, 0.005, 0.01, 0.01, 0.02, 0.02, 0.04, 0.04])
    assert {r["law"] for r in rows} == {"raw", "robust"}
    own = summary["compare"]["feed_forward"]["estimate"]
    assert own["reached"] == summary["dynamics"]["unicycle"]["epsilon"]["1"]["reached"]
    assert set(summary["compare"]["feed_forward"]) == {"estimate", "none"}
    plain = fleet("sim", str(PAPER), "--swarms", "5", "--duration", "10", "--compare",
                  "--no-plots", "--out", str(tmp_path / "p"), cwd=tmp_path)
    assert plain.returncode == 0 and "nothing to compare" in plain.stdout


def test_a_swarm_at_the_source_orbits_there_and_does_not_search():
    """At the peak the gradient truly vanishes and stays untrusted under noise; the readings
    are the highest the swarm has had, so it must orbit, not fly search legs away (before the
    out-of-plume rule, 99 of these 100 swarms searched again and again: 5.5 % of the time)."""
    from fleet.core.fields import GaussianField
    from fleet.core.guidance import GuidanceConfig
    from fleet.sim import swarms
    from fleet.sim.dynamics import UnicycleDynamics
    from fleet.sim.sampled import SampledLaw, simulate_sampled

    field = GaussianField.isotropic(1.0, (0.0, 0.0), 10.0)
    pos, heads = swarms.random_swarms(100, 5, centroid_std=1e-3, radius=(0.5, 2.0), seed=2)
    law = SampledLaw(0.1, GuidanceConfig(noise_std=0.02, filter="kalman", search="square",
                                         hessian=field.hessian_bound, scale=10.0))
    res, searching = simulate_sampled(field, pos + [15.0, 0.0], heads, UnicycleDynamics(), law,
                                      300.0, epsilons=(1.0, 3.0))
    assert np.all(~np.isnan(res.stats.first_time))  # all got there
    assert searching.mean() < 0.005
    assert np.median(res.stats.orbit_radius) < 2.0
