"""End to end: the station honours what an aircraft says of itself: disarmed or in a failsafe,
it leaves the swarm and gets no more turn commands."""

from __future__ import annotations

import pytest
from e2e_util import fly_against_fakes
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from test_resilience_e2e import packets

pytestmark = pytest.mark.e2e


@pytest.mark.slow
def test_a_disarmed_vehicle_and_one_in_a_failsafe_leave_the_swarm(tmp_path):
    """Vehicle 3 is disarmed by force and vehicle 4 reports MAV_STATE_CRITICAL (ArduPilot in a
    failsafe) 30 s into their guided flight. Today the station kept a disarmed aircraft in the
    swarm and sent it hundreds more turn commands. Now each leaves with an event naming why,
    its commands stop within a control tick or two of the heartbeat that said so, and the
    other three seek on."""
    run, _ = fly_against_fakes(tmp_path, "honour", "--disarm=3:+30", "--status=4:+30:CRITICAL")
    assert "vehicle 3 disarmed: out of the swarm" in run.stderr, run.stderr
    assert "vehicle 4 reports CRITICAL: out of the swarm" in run.stderr, run.stderr
    assert run.returncode == 0 and run.manifest["summary"]["converged"], run.stdout
    beats = packets(run, "HEARTBEAT")
    told = {
        3: min(t for t, m in beats if m.get_srcSystem() == 3
               and not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
        4: min(t for t, m in beats if m.get_srcSystem() == 4
               and m.system_status == mavlink.MAV_STATE_CRITICAL),
    }
    turns = packets(run, "SET_ATTITUDE_TARGET")
    for sysid, t in told.items():
        before = [c for c, m in turns if m.target_system == sysid and c < t]
        after = [c for c, m in turns if m.target_system == sysid and c > t + 0.5]
        # paced (fleet.link.pacing): a held bank is refreshed every second, a new one sent at once
        assert len(before) > 5 and after == [], (sysid, len(before), after[:3])
    seeking = run.manifest["summary"]["seeking"]
    assert seeking["3"] < seeking["1"] - 20 and seeking["4"] < seeking["1"] - 20, seeking


@pytest.mark.slow
def test_a_vehicle_that_reports_it_has_landed_leaves_the_swarm(tmp_path):
    """Vehicle 2's EXTENDED_SYS_STATE says ON_GROUND 30 s into its guided flight (its land
    detector's word) while it still flies armed in GUIDED. Before, the station did not read the
    landed state and kept it in the sums; now it leaves with an event, its turn commands stop,
    and the others seek on."""
    run, _ = fly_against_fakes(tmp_path, "landed", "--landed=2:+30")
    assert "vehicle 2 landed: out of the swarm" in run.stderr, run.stderr
    assert run.returncode == 0 and run.manifest["summary"]["converged"], run.stdout
    landed = min(t for t, m in packets(run, "EXTENDED_SYS_STATE")
                 if m.get_srcSystem() == 2 and m.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND)
    turns = [c for c, m in packets(run, "SET_ATTITUDE_TARGET") if m.target_system == 2]
    # Paced (fleet.link.pacing): a held bank is refreshed every second, a new one sent at once.
    assert len([c for c in turns if c < landed]) > 5, len(turns)
    assert [c for c in turns if c > landed + 1.5] == []
    seeking = run.manifest["summary"]["seeking"]
    assert seeking["2"] < seeking["1"] - 20, seeking
