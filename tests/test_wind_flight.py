"""End to end in wind: the station flies the fakes (their SITL-style wind) over real UDP, knows the
wind, and says what it means for the mission (issue 20)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from e2e_util import MISSIONS, fleet_run, mission_copy
from fakes_util import free_base_port

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

# The default mission's line: from home toward the source at (800, 600), 53 deg from North.
LINE = (0.8, 0.6)


def fly_in(tmp_path, name: str, wind: tuple[float, float], *, seed: int = 3, **sections):
    tmp_path.mkdir(parents=True, exist_ok=True)
    vehicles = {"wind": list(wind), **sections.pop("vehicles", {})}
    swarm = {"seed": seed, **sections.pop("swarm", {})}
    mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / f"{name}.toml",
                           vehicles=vehicles, swarm=swarm, **sections)
    return fleet_run(mission, tmp_path / "runs", "--base-port", str(free_base_port(5)))


def assert_estimate(wind: dict, truth: tuple[float, float]) -> None:
    """The swarm's estimate within 1 m/s and 10 deg of the fakes' wind (the issue's target)."""
    speed = math.hypot(*truth)
    assert abs(wind["speed"] - speed) <= 1.0, wind
    truth_from = math.degrees(math.atan2(-truth[0], -truth[1])) % 360
    assert abs(math.remainder(wind["from_deg"] - truth_from, 360.0)) <= 10.0, wind


def test_a_headwind_flight_is_bounded_at_the_ground_speed_the_wind_allows(tmp_path):
    """Today a 9 m/s headwind read "ratio 2.79": the bound used the airspeed. Against the 6 m/s
    the wind leaves along the line, the same flight is near the bound, and the summary names
    the wind the swarm estimated."""
    wind = (-9.0 * LINE[0], -9.0 * LINE[1])
    run = fly_in(tmp_path, "headwind", wind, run={"duration": 300.0})
    assert run.returncode == 0, run.stdout + run.stderr
    summary = run.manifest["summary"]
    assert_estimate(summary["wind"], wind)
    assert summary["wind"]["ground_speed"] == pytest.approx(6.0, abs=0.5)
    ratio = summary["time_to_source"] / summary["straight_line_bound"]
    assert 0.9 <= ratio <= 1.3, summary
    assert "over ground" in run.stdout and "wind: 9." in run.stdout
    assert "m/s over ground toward the source, straight-line bound" in run.stderr


def test_a_mission_too_short_for_its_headwind_is_told_so_at_the_start(tmp_path):
    """Today an 11 m/s headwind ran out of time with no word. The settled estimate (a few
    seconds into seeking) gives the least time the source needs; the run says it is longer
    than the mission's duration, and then runs out of it."""
    wind = (-11.0 * LINE[0], -11.0 * LINE[1])
    run = fly_in(tmp_path, "short", wind, run={"duration": 90.0})
    assert run.returncode == 1, run.stdout + run.stderr
    warned = [line for line in run.stderr.splitlines() if "the mission's duration is 90 s" in line]
    assert warned and "warn" in warned[0], run.stderr
    assert float(warned[0].split("]")[0].strip("[ s")) < 15.0  # at the start of seeking
    assert_estimate(run.manifest["summary"]["wind"], wind)


@pytest.mark.parametrize("wind", [(-4.8, 6.4), (4.8, -6.4)], ids=["from-SE", "from-NW"])
def test_an_8_m_s_crosswind_flight_makes_good_the_line(tmp_path, wind):
    """Today the swarm drifted sideways in an 8 m/s crosswind (1.34-1.58 of the bound on seed
    2, pointing noses along m_d). Steering the ground track with the formation-whitened L_hat,
    seeds 1-3 fly within 1.00-1.15 of the wind-aware bound by hand (median 1.05); a loaded
    machine moves each by a few hundredths, hence the margins."""
    ratios = []
    for seed in (1, 2, 3):
        run = fly_in(tmp_path / f"seed{seed}", "crosswind", wind, seed=seed,
                     control={"steer": "course", "gradient": "whitened"})
        assert run.returncode == 0, run.stdout + run.stderr
        summary = run.manifest["summary"]
        assert_estimate(summary["wind"], wind)
        # crabbing: sqrt(15^2 - 8^2) = 12.7 m/s, give or take the start's few degrees off the line
        assert summary["wind"]["ground_speed"] == pytest.approx(math.sqrt(15**2 - 8**2), abs=1.0)
        ratios.append(summary["time_to_source"] / summary["straight_line_bound"])
    assert max(ratios) <= 1.20 and sorted(ratios)[1] <= 1.10, ratios


def test_a_gusty_windy_run_replays_with_the_same_commands(tmp_path):
    """missions/windy.toml (8 m/s across, 2 m/s gusts, the track steered with the whitened
    L_hat): its replay with the mission carries every report in the wind the tick recorded
    and steers by the same courses, so the recomputed commands are the recorded ones."""
    from replay_util import assert_recomputes_the_commands

    from fleet.record import blueprint as bp

    run = fleet_run(MISSIONS / "windy.toml", tmp_path / "runs", "--base-port",
                    str(free_base_port(5)))
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.manifest["summary"]["wind"]["speed"] > 6.0
    rec = assert_recomputes_the_commands(run.folder, MISSIONS / "windy.toml",
                                         tmp_path / "replay.rrd")
    times, winds = rec.scalars(bp.WIND_SPEED)
    assert len(times) > 100 and np.nanmedian(winds[:, 0]) > 6.0  # the estimate, recorded
