"""The link plan (fleet.link.budget): what one aircraft's share of a radio carries."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fleet.errors import MissionError
from fleet.link import budget
from fleet.mission.check import parse_mission

MISSION = """
name = "b"
[field]
kind = "gaussian"
[swarm]
count = 5
"""


@given(st.floats(250.0, 1e5), st.floats(0.5, 100.0), st.booleans(), st.booleans())
def test_a_plan_spends_at_most_its_headroom_of_the_budget(b, rate, sensor, signed):
    b = max(b, budget.minimum_budget(sensor, signed))
    p = budget.plan(b, rate, vehicle_sensor=sensor, signed=signed)
    assert p.planned <= budget.HEADROOM * b * (1 + 1e-9)
    # The control tick keeps the mission's rate; the budget paces the commands.
    assert p.tick_hz == rate
    assert min(budget.MIN_TICK_HZ, rate) - 1e-9 <= p.command_hz <= rate
    # Every command follows a position report newer than the one before it.
    assert p.streams["GLOBAL_POSITION_INT"] >= p.command_hz
    assert p.command_spacing == pytest.approx(1.0 / p.command_hz)
    assert p.command_step > 0
    for name in budget.STOPPED:
        assert p.streams[name] == 0.0
    assert ("NAMED_VALUE_FLOAT" in p.streams) == sensor


def test_the_default_budget_carries_positions_and_commands_for_a_radio():
    p = budget.plan(1000.0, 10.0)
    assert p.planned <= 800.0
    assert p.tick_hz == 10.0  # ticks on predicted states between the reports
    # 6.41 before WIND (24 B at the 1 Hz status rate) joined the plan
    assert 5.0 <= p.command_hz < 10.0 and p.command_hz == pytest.approx(6.20, abs=0.01)
    assert p.streams["WIND"] == 1.0
    assert p.streams["ATTITUDE"] == 0.0  # the heading comes from GLOBAL_POSITION_INT.hdg
    assert p.streams["GLOBAL_POSITION_INT"] == pytest.approx(1.5 * p.command_hz)
    assert "control at 10 Hz on predicted states" in p.describe()


def test_a_large_budget_flies_the_asked_rate_with_attitude():
    p = budget.plan(3700.0, 10.0)
    assert p.tick_hz == 10.0 and p.streams["ATTITUDE"] == 10.0


def test_no_budget_is_the_unbudgeted_stream_set_and_every_tick():
    p = budget.plan(0.0, 20.0, vehicle_sensor=True)
    assert p.tick_hz == p.command_hz == 20.0
    assert p.command_step == 0.0 and p.command_spacing == 0.0  # a command every tick
    assert p.streams == {"GLOBAL_POSITION_INT": 40.0, "ATTITUDE": 20.0, "VFR_HUD": 2.0,
                         "SYS_STATUS": 1.0, "EXTENDED_SYS_STATE": 1.0, "WIND": 1.0,
                         "NAMED_VALUE_FLOAT": 40.0}


def test_frame_sizes_are_mavlink2_frames():
    assert budget.frame_bytes("HEARTBEAT") == 10 + 9 + 2
    assert budget.frame_bytes("GLOBAL_POSITION_INT") == 40
    assert budget.frame_bytes("SET_ATTITUDE_TARGET", signed=True) == 10 + 39 + 2 + 13


def test_a_budget_below_one_tick_a_second_is_refused_naming_the_least():
    least = budget.minimum_budget()
    with pytest.raises(ValueError, match=f"at least {least:.0f} B/s"):
        budget.plan(least - 1.0, 10.0)
    assert budget.plan(least, 10.0).command_hz == pytest.approx(budget.MIN_TICK_HZ)


def test_a_mission_with_a_budget_too_small_is_one_line_naming_the_key():
    with pytest.raises(MissionError, match=r"\[link\] budget: 100 B/s per aircraft cannot carry"):
        parse_mission(MISSION + "[link]\nbudget = 100\n")
    assert parse_mission(MISSION).link.budget == 1000.0
    assert parse_mission(MISSION + "[link]\nbudget = 0\n").link.budget == 0.0
