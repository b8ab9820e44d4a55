"""The wind-shaped gas plume (fleet.core.plume): Briggs' spreads, mass carried downwind, where its
maximum lies, and the mission table that names it. Pure math but for the one flight."""

from __future__ import annotations

import math

import numpy as np
import pytest
from e2e_util import MISSIONS, fleet_run
from fakes_util import free_base_port

from fleet.core import fields
from fleet.core.plume import PlumeField, spreads
from fleet.errors import MissionError
from fleet.mission.check import parse_mission

WIND = (-4.0, -3.0)  # 5 m/s toward the south-west
DOWN = np.array(WIND) / 5.0


def plume(**kw) -> PlumeField:
    args = {"source_at": (800.0, 600.0), "wind": WIND, "rate": 1000.0, "height": 120.0,
            "radius": 20.0, "stability": "D", "altitude": 120.0, **kw}
    return PlumeField(**args)


def test_briggs_open_country_spreads():
    s_y, s_z = spreads(1000.0, "D")
    assert s_y == pytest.approx(80.0 / math.sqrt(1.1))
    assert s_z == pytest.approx(60.0 / math.sqrt(2.5))
    s_y, s_z = spreads(1000.0, "F")
    assert (s_y, s_z) == pytest.approx((40.0 / math.sqrt(1.1), 16.0 / 1.3))


@pytest.mark.parametrize("distance", [200.0, 1000.0])
def test_the_plume_carries_the_release_rate_downwind(distance):
    """Across any plane downwind, the flux U x the integral of C over y and z >= 0 (the ground
    reflects) is the release rate."""
    f = plume()
    centre = np.array(f.source_at) + distance * DOWN
    s_y, s_z = spreads(distance + f._frame[2], "D")
    y = np.linspace(-8 * s_y, 8 * s_y, 801)
    z = np.linspace(0.0, f.height + 8 * s_z, 801)
    across = np.array([-DOWN[1], DOWN[0]])
    points = centre + y[:, None, None] * across
    points = np.broadcast_to(points, (len(y), len(z), 2))
    c = f.value(points, np.broadcast_to(z, (len(y), len(z))))
    flux = 5.0 * np.trapezoid(np.trapezoid(c, z, axis=1), y)
    assert flux == pytest.approx(1000.0, rel=0.01)


def test_its_maximum_is_the_source_at_release_height_and_downwind_far_above_it():
    f = plume()
    np.testing.assert_allclose(f.source, f.source_at, atol=0.5)
    high = f.maximum(220.0)  # 100 m above the release: where s_z has grown to about 100 m
    along = (high - np.array(f.source_at)) @ DOWN
    assert 500.0 < along < 5000.0
    at = float(f.value(high, 220.0))
    for step in (-50.0, 50.0):
        assert f.value(high + step * DOWN, 220.0) < at
        assert f.value(high + step * np.array([-DOWN[1], DOWN[0]]), 220.0) < at


def test_the_plume_is_symmetric_across_the_wind_and_gone_upwind():
    f = plume()
    s = np.array(f.source_at)
    across = np.array([-DOWN[1], DOWN[0]])
    for d in (100.0, 600.0):
        left, right = f.value(s + d * DOWN + 30 * across), f.value(s + d * DOWN - 30 * across)
        assert left == pytest.approx(right, rel=1e-12)
        assert f.value(s + d * DOWN) > left
    assert f.value(s - 100.0 * DOWN) < 1e-4 * f.value(s)
    g = f.gradient(s + 300.0 * DOWN + 40 * across)  # off the axis: back toward it, and upwind
    assert g @ -across > 0 and g @ -DOWN > 0


def test_a_plume_describes_itself_for_the_fakes_sensor():
    f = plume(stability="B")
    again = fields.from_description(fields.describe(f))
    assert again == f
    assert fields.length_scale(f) == 20.0


def test_a_plume_table_takes_the_mission_wind_and_names_bad_keys():
    m = parse_mission((MISSIONS / "plume.toml").read_text(), MISSIONS / "plume.toml")
    f = m.field_model
    assert isinstance(f, PlumeField)
    assert f.wind == (-4.0, -3.0) and f.height == pytest.approx(106.0)  # the middle layer
    text = (MISSIONS / "plume.toml").read_text().replace('stability = "B"', 'stability = "G"')
    with pytest.raises(MissionError, match=r"\[field\] stability: expected a Pasquill class"):
        parse_mission(text, MISSIONS / "plume.toml")


@pytest.mark.e2e
@pytest.mark.slow
def test_the_plume_mission_finds_the_source_and_replays_its_commands(tmp_path):
    """missions/plume.toml fits the plume's curvature across the wind the swarm estimates
    ([control] gradient = "crosswind"): the flight finds the source, and its replay with the
    mission recomputes the recorded commands from the readings and the wind each tick
    recorded (the law's fit depends on it)."""
    from replay_util import assert_recomputes_the_commands

    run = fleet_run(MISSIONS / "plume.toml", tmp_path / "runs", "--base-port",
                    str(free_base_port(5)))
    assert run.returncode == 0, run.stdout + run.stderr
    summary = run.manifest["summary"]
    assert summary["converged"] and summary["final_distance"] < 100.0
    assert summary["time_to_source"] / summary["straight_line_bound"] < 1.3
    assert_recomputes_the_commands(run.folder, MISSIONS / "plume.toml", tmp_path / "replay.rrd")
