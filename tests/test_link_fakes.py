"""fleet.link against the real fake autopilot process (`python -m fakes`) over UDP."""

import math
import os
import signal
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fakes.ports import free_base_port
from fleet.errors import CommandRejected
from fleet.link.actions import Action
from fleet.link.link import Link
from fleet.link.tlog import TlogWriter
from fleet.link.turns import TurnConfig, Turns

# Live: real processes or sockets on 127.0.0.1, on their clocks (run one at a time).
pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[1]
HOME = (-35.363261, 149.165230)  # the fakes' default home (SITL CMAC)
STARTS = [(100.0, 200.0, 100.0, 0.0), (-150.0, 50.0, 110.0, 90.0), (0.0, -250.0, 120.0, 225.0)]
STREAMS = {"GLOBAL_POSITION_INT": 10, "ATTITUDE": 10, "VFR_HUD": 2}


@contextmanager
def fakes(*args, vehicles=3, speedup=5.0):
    """`python -m fakes` in a subprocess; yields the udpout endpoints of its vehicles."""
    base = free_base_port(vehicles)
    cmd = [sys.executable, "-m", "fakes", "--vehicles", str(vehicles), "--base-port", str(base),
           "--speedup", str(speedup), *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    try:
        line = proc.stdout.readline()
        assert line.strip() == f"fakes: ready {vehicles} vehicles", proc.stderr.read()
        yield [f"udpout:127.0.0.1:{base + 10 * i}" for i in range(vehicles)]
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)


def _starts():
    return ["--start=" + ",".join(map(str, row)) for row in STARTS]


def spin_until(link, predicate, vehicle_seconds):
    """Poll until predicate(events so far) or `vehicle_seconds` of link time pass."""
    events, end = [], link.clock.now() + vehicle_seconds
    while link.clock.now() < end:
        events += link.poll(0.05)
        if predicate(events):
            break
    return events


def test_vehicles_are_discovered_with_their_ids_at_the_start_positions():
    with fakes(*_starts()) as endpoints, Link(endpoints, HOME) as link:
        assert link.wait_for_vehicles(3, timeout=10.0) == [1, 2, 3]
        for sysid in (1, 2, 3):
            Action(link).request_message(sysid, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)
        spin_until(link, lambda _: all(s.t_position >= 0 for s in link.states.values()), 5.0)
        for sysid, (east, north, alt, hdg) in enumerate(STARTS, start=1):
            s = link.states[sysid]
            # Flying at 15 m/s since sim time 0: allow for the distance covered so far.
            travelled = 16.0 * s.t_position + 1.0
            assert np.hypot(*(s.position - (east, north))) <= travelled
            assert abs(s.altitude - alt) <= 2.0 + 5.0 * s.t_position
            # hdg is clockwise from North; alpha = pi/2 - psi, turning at most g*tan(45)/V.
            alpha = math.radians(90.0 - hdg)
            assert abs(math.remainder(s.heading - alpha, 2 * math.pi)) <= 0.7 * s.t_heading + 0.05
            assert s.mode == "LOITER" and s.armed


def test_heading_and_turn_sign_follow_the_paper_convention_in_guided():
    with fakes(*_starts(), "--roll-tau", "0") as endpoints, Link(endpoints, HOME) as link:
        link.wait_for_vehicles(3, timeout=10.0)
        link.wait(Action(link).request_streams(STREAMS))
        Action(link).set_mode(1, "GUIDED")
        spin_until(link, lambda _: False, 1.0)
        before = link.states[1].heading
        t0 = link.clock.now()
        while link.clock.now() - t0 < 2.0:  # omega = +0.2 rad/s: counter-clockwise
            phi = Turns(link, TurnConfig()).send([1], [0.2])
            link.poll(0.02)
        turned = math.remainder(link.states[1].heading - before, 2 * math.pi)
    assert phi[0] < 0  # a left bank
    assert 0.2 < turned < 0.2 * 3.5  # about 0.2 rad/s for 2 s (plus ACK/stream lag)


def test_silenced_vehicle_is_lost_within_3_s_of_vehicle_time_and_taken_back():
    with fakes(*_starts(), "--fault", "2:4:9") as endpoints, Link(endpoints, HOME) as link:
        link.wait_for_vehicles(3, timeout=10.0)
        link.wait(Action(link).request_streams(STREAMS))
        events = spin_until(link, lambda ev: any("vehicle 2 lost" in e.text for e in ev), 10.0)
        sim_at_lost = link.states[1].t_position  # the live vehicles carry the sim time
        assert any(e.vehicle == 2 and "lost" in e.text for e in events)
        # Silent from sim time 4; its last heartbeat came in the second before that.
        assert 4.0 + 2.0 - 0.2 <= sim_at_lost <= 4.0 + 3.0 + 0.3
        assert link.ids() == [1, 3]
        t1 = link.states[1].t_position
        events = spin_until(link, lambda ev: any("vehicle 2 back" in e.text for e in ev), 8.0)
        assert any(e.vehicle == 2 and "back" in e.text for e in events)
        assert link.states[1].t_position > t1 and link.states[3].t_position > t1
        assert link.ids() == [1, 2, 3]
        assert link.clock.rate == pytest.approx(5.0, rel=0.15)


def test_commands_are_acked_by_vehicle_and_rejections_name_the_result():
    with fakes(*_starts()) as endpoints, Link(endpoints, HOME) as link:
        link.wait_for_vehicles(3, timeout=10.0)
        with pytest.raises(CommandRejected, match="vehicle 2: GUIDED_CHANGE_ALTITUDE .*FAILED"):
            Action(link).change_altitude(2, 150.0)  # not in GUIDED yet
        handles = link.wait([Action(link).set_mode(i, "GUIDED", wait=False) for i in (1, 2, 3)])
        assert all(h.ok for h in handles)
        assert Action(link).change_altitude(2, 150.0).ok
        with pytest.raises(CommandRejected, match="vehicle 3: .*UNSUPPORTED"):
            link.command(3, mavlink.MAV_CMD_USER_1)
        spin_until(link, lambda _: all(s.mode == "GUIDED" for s in link.states.values()), 3.0)
        assert [link.states[i].mode for i in (1, 2, 3)] == ["GUIDED"] * 3


def test_tlog_of_a_session_with_the_fakes_reads_back_with_the_same_count(tmp_path):
    path = tmp_path / "session.tlog"
    with fakes(*_starts()) as endpoints, TlogWriter(path) as tlog, \
            Link(endpoints, HOME, tlog=tlog) as link:
        link.wait_for_vehicles(3, timeout=10.0)
        link.wait(Action(link).request_streams(STREAMS))
        spin_until(link, lambda _: False, 2.0)
    conn = mavutil.mavlink_connection(str(path))
    n = 0
    while conn.recv_match() is not None:
        n += 1
    assert n == tlog.packets > 50
