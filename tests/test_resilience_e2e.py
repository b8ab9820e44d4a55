"""End to end: the swarm survives what real radio links and aircraft do to it: reboots, late
joins, lossy links, silences at the end of a mission, endpoints that never answer."""

from __future__ import annotations

import re

import numpy as np
import pytest
from e2e_util import MISSIONS, fleet_run, fly_against_fakes, mission_copy
from fakes_util import free_base_port
from pymavlink import mavutil

from fleet.link.pacing import REFRESH
from fleet.link.turns import REJOINING_MARK
from fleet.record import blueprint as bp
from fleet.record.rrd import RrdRecording

pytestmark = pytest.mark.e2e
SPEEDUP = 10.0  # the default mission's: wall seconds in the tlog times this are vehicle seconds
LOITER = 12


def packets(run, types):
    """(tlog stamp in vehicle seconds, message) of every packet of `types` in the run's tlog."""
    conn = mavutil.mavlink_connection(str(run.folder / "session.tlog"))
    out = []
    while (msg := conn.recv_match(type=types)) is not None:
        out.append((msg._timestamp * SPEEDUP, msg))
    return out


def fly(tmp_path, name: str, run: dict | None = None, **vehicles) -> object:
    mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / f"{name}.toml",
                           vehicles=vehicles, **({"run": run} if run else {}))
    run = fleet_run(mission, tmp_path / "runs", "--base-port", str(free_base_port(5)))
    assert run.folder is not None, run.stderr
    return run


def back_in_the_swarm(run, sysid: int, after: float) -> tuple[float, float]:
    """(vehicle time of `sysid`'s first packet after a gap in its traffic beginning after
    `after`, vehicle seconds from it to the first turn command it got)."""
    heard = [t for t, m in packets(run, None) if m.get_srcSystem() == sysid]
    gaps = [(b - a, b) for a, b in zip(heard, heard[1:], strict=False) if a > after]
    _, first = max(gaps)
    commands = [t for t, m in packets(run, "SET_ATTITUDE_TARGET")
                if m.target_system == sysid and t > first]
    return first, commands[0] - first


def command_rate(run, sysid: int, start: float, seconds: float) -> float:
    """Turn commands per second of vehicle time `sysid` got over [start, start + seconds]."""
    times = [t for t, m in packets(run, "SET_ATTITUDE_TARGET")
             if m.target_system == sysid and start <= t <= start + seconds]
    return len(times) / seconds


@pytest.mark.slow
def test_a_rebooted_vehicle_is_admitted_again_and_seeks_within_5_s(tmp_path):
    """Vehicle 3's autopilot resets 40 s in (2 s down, streams back to its heartbeat only,
    its clock from 0), as ArduPlane does. The station asks again for its streams, GUIDED and
    its layer, and commands it again within 5 s of its first packet."""
    run = fly(tmp_path, "reboot", reboots=[{"vehicle": 3, "at": 40.0}])
    assert run.returncode == 0, run.stdout + run.stderr
    assert re.search(r"vehicle 3 (rebooted|stopped sending positions)", run.stderr)
    first, delay = back_in_the_swarm(run, 3, after=20.0)
    assert delay <= 5.0
    # Commanded again: paced (fleet.link.pacing), a held bank refreshed every second at least,
    # at most the commands the link budget carries (6.4 Hz of the 10 asked at 1000 B/s).
    rate = command_rate(run, 3, first + delay, 10.0)
    assert 0.8 / REFRESH <= rate <= run.manifest["summary"]["link"]["command_hz"] * 1.1
    intervals = [t for t, m in packets(run, "COMMAND_LONG")
                 if m.target_system == 3 and m.command == 511 and t > first]
    assert intervals  # its streams were asked for again
    assert run.manifest["summary"]["final"]["3"] == "LOITER"


@pytest.mark.slow
def test_a_late_joiner_is_admitted_and_flies_into_the_swarm(tmp_path):
    """Vehicle 5 powers on 40 s into the flight, far behind the swarm: it gets its streams,
    GUIDED, a layer and turn commands within 5 s, flies after the swarm and enters the sums
    once inside the formation (by then orbiting the source), without spoiling it."""
    run = fly(tmp_path, "late", run={"hold": 0.0, "duration": 130.0},
              power_on=[{"vehicle": 5, "at": 40.0}], wait=2.0)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "going on with 4 of 5 vehicles [1, 2, 3, 4]" in run.stderr
    assert "vehicle 5 joined" in run.stderr
    first = min(t for t, m in packets(run, None) if m.get_srcSystem() == 5)
    intervals = [t for t, m in packets(run, "COMMAND_LONG")
                 if m.target_system == 5 and m.command == 511]
    assert intervals and intervals[0] - first < 2.0
    commands = [t for t, m in packets(run, "SET_ATTITUDE_TARGET") if m.target_system == 5]
    assert commands[0] - first <= 5.0
    assert "vehicle 5 is inside the formation: in the sums" in run.stderr
    summary = run.manifest["summary"]
    assert summary["converged"] and summary["seeking"].get("5", 0) > 0
    # and it did not spoil it: the centroid stays near the source over the last 20 s (the
    # distance at the last tick alone races with the orbit and the lock watch: 115 m once on a
    # loaded machine, where the median of the last 20 s is 25-38 m)
    t, distance = RrdRecording(run.folder / "session.rrd").scalars(bp.DISTANCE)
    distance = np.asarray(distance, dtype=float).reshape(len(t), -1)[:, 0]
    assert np.median(distance[t >= t[-1] - 20.0]) < 100.0


@pytest.mark.slow
def test_lossy_links_declare_no_false_losses(tmp_path):
    """20 % of the datagrams lost each way: heartbeats go missing three at a time, but the
    positions still arrive about ten times a second, so no vehicle is declared lost and the swarm
    converges."""
    run = fly(tmp_path, "lossy", impairments=[{"loss": 0.2}])
    assert run.returncode == 0, run.stdout + run.stderr
    assert " lost: " not in run.stderr
    assert run.manifest["summary"]["lost"] == {}


@pytest.mark.slow  # over 4 s: make test stays under 3 min
def test_the_end_mode_waits_for_a_silent_vehicle_and_names_one_that_never_answers(tmp_path):
    """Vehicle 2 is silent when the mission ends and back a few seconds later: the end mode
    is retried until it takes it. Vehicle 4 is silent for good: the summary names it."""
    mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / "end.toml",
                           run={"duration": 30.0, "hold": 0.0},
                           vehicles={"faults": [{"vehicle": 2, "silent_at": 25.0,
                                                 "back_at": 40.0},
                                                {"vehicle": 4, "silent_at": 25.0}]})
    run = fleet_run(mission, tmp_path / "runs", "--base-port", str(free_base_port(5)))
    assert run.folder is not None, run.stderr
    heartbeats = [m for _, m in packets(run, "HEARTBEAT") if m.get_srcSystem() == 2]
    assert heartbeats[-1].custom_mode == LOITER
    summary = run.manifest["summary"]
    assert summary["unconfirmed"] == {"4": "lost"}
    assert summary["final"]["2"] == "LOITER"
    assert "not confirmed in LOITER: v4 (lost)" in run.stdout


@pytest.mark.slow
def test_start_up_names_each_vehicle_as_it_joins_and_the_endpoints_that_never_answer(tmp_path):
    run, _ = fly_against_fakes(tmp_path, "three", aircraft=3, silent=2,
                               vehicles={"wait": 3.0}, run={"duration": 20.0})
    assert run.returncode in (0, 1), run.stdout + run.stderr
    lines = run.stderr.splitlines()
    going = next(i for i, x in enumerate(lines) if "going on with 3 of 5" in x)
    assert sum("joined (" in x for x in lines[:going]) == 3
    silent = re.search(r"no answer on (.*)$", lines[going]).group(1).split(", ")
    assert len(silent) == 2 and all(s.startswith("udpout:127.0.0.1:") for s in silent)


@pytest.mark.slow
def test_a_long_drop_out_does_not_wreck_the_formation(tmp_path):
    """Vehicle 2 silent for 15 s from 40 s (its dead-man loiter keeps it far behind): once
    back it is commanded toward the swarm (marked as flying back) and kept out of the sums while
    outside the formation, and the swarm converges (on today's main, 3 of 3 seeds did not)."""
    run = fly(tmp_path, "drop", faults=[{"vehicle": 2, "silent_at": 40.0, "back_at": 55.0}])
    assert run.returncode == 0, run.stdout + run.stderr
    first, delay = back_in_the_swarm(run, 2, after=30.0)
    assert delay <= 5.0
    marks = [m.thrust for t, m in packets(run, "SET_ATTITUDE_TARGET")
             if m.target_system == 2 and t > first]
    assert marks and marks[0] == REJOINING_MARK  # flying back first, not in the sums
    rec = RrdRecording(run.folder / "session.rrd")
    _, values = rec.scalars("series/degeneracy")
    assert np.nanmin(values[len(values) // 2:]) > 0.05  # no rigid, stretched formation
