"""The default mission fits a telemetry radio: bytes each way per aircraft, counted from its own
tlog by pymavlink (independent of the station's counters), and the station's own figures."""

from __future__ import annotations

import re
from collections import defaultdict

import pytest
from e2e_util import MISSIONS, fleet_run, mission_copy
from fakes_util import free_base_port
from pymavlink import mavutil

from fleet.link.ticklog import TICK_PAYLOAD

pytestmark = pytest.mark.e2e
ONE_FLIGHT = pytest.mark.xdist_group("default-run")  # conftest default_run, flown once

GCS = 255


def traffic_per_vehicle_second(tlog) -> dict[int, tuple[float, float]]:
    """sysid -> (bytes/s from the aircraft, bytes/s to it), per second of the aircraft's own
    time (its GLOBAL_POSITION_INT time_boot_ms span). The station's heartbeat, which names no
    target, is shared out evenly; a broadcast command (target 0) counts for every aircraft. The
    station's tick records (fleet.link.ticklog) are in the tlog only, never on the wire."""
    conn = mavutil.mavlink_connection(str(tlog), dialect="ardupilotmega")
    up, down = defaultdict(int), defaultdict(int)
    shared = 0
    boot = defaultdict(list)
    while (msg := conn.recv_match()) is not None:
        if msg.get_type() == "BAD_DATA" or (msg.get_type() == "TUNNEL"
                                            and msg.payload_type == TICK_PAYLOAD):
            continue
        size = len(msg.get_msgbuf())
        src = msg.get_srcSystem()
        if src == GCS:
            target = getattr(msg, "target_system", 0)
            if target:
                down[target] += size
            else:
                shared += size
        else:
            up[src] += size
            if msg.get_type() == "GLOBAL_POSITION_INT":
                boot[src].append(msg.time_boot_ms)
    out = {}
    for sysid, times in boot.items():
        span = (max(times) - min(times)) * 1e-3
        out[sysid] = (up[sysid] / span, (down[sysid] + shared / len(boot)) / span)
    return out


@ONE_FLIGHT
def test_the_default_mission_fits_1000_bytes_a_second_per_aircraft(default_run):
    traffic = traffic_per_vehicle_second(default_run.folder / "session.tlog")
    assert sorted(traffic) == [1, 2, 3, 4, 5]
    for sysid, (up, down) in traffic.items():
        # Today's default plan (positions at 20 Hz, ATTITUDE at 10 Hz, a command every tick)
        # costs about 1600 B/s; a 57600-baud radio moves about 5 kB/s shared by everything.
        assert up + down <= 1000.0, (sysid, up, down)
        # Positions and commands flowed: at least a held command refreshed every second and
        # the station's heartbeat (51 + 21 B/s), paced (fleet.link.pacing) far below the 6.4
        # commands a second the budget would carry.
        assert up > 200.0 and 60.0 < down < 250.0, (sysid, up, down)


@ONE_FLIGHT
def test_the_summary_reports_the_bytes_each_way_as_the_tlog_counts_them(default_run):
    traffic = traffic_per_vehicle_second(default_run.folder / "session.tlog")
    link = default_run.manifest["summary"]["link"]
    assert link["budget"] == 1000.0
    for sysid, (up, down) in traffic.items():
        mine = link["per_vehicle"][str(sysid)]
        # The station counts every datagram it reads or sends, the tlog holds the same packets;
        # the spans differ slightly (first packet to last against first to last position).
        assert mine["up"] == pytest.approx(up, rel=0.05)
        assert mine["down"] == pytest.approx(down, rel=0.05)
    assert re.search(r"^link: \d+ B/s up, \d+ B/s down per aircraft \(median; budget 1000 B/s",
                     default_run.stdout, re.MULTILINE), default_run.stdout


def radio_drops(run) -> int:
    """Datagrams the fakes' shared radio dropped for a full buffer (their log's last word)."""
    found = re.search(r"(\d+) datagrams dropped by full radio buffers",
                      (run.folder / "fakes.log").read_text())
    return int(found.group(1)) if found else 0


@pytest.mark.slow
@pytest.mark.parametrize("budget", [0, 1000])
def test_five_aircraft_share_one_57600_baud_radio_only_within_the_budget(tmp_path, budget):
    """One 5 kB/s radio for all five aircraft, both ways: unbudgeted (about 2 kB/s each) its
    buffer overflows all the flight; at the default budget (about 800 B/s each) it holds."""
    mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / "radio.toml",
                           vehicles={"radio": 5000.0}, link={"budget": float(budget)})
    run = fleet_run(mission, tmp_path / "runs", "--base-port", str(free_base_port(5)))
    drops = radio_drops(run)
    if budget:
        assert run.returncode == 0, run.stdout + run.stderr
        assert drops < 50, drops  # the odd admission burst, not the flight
    else:
        assert drops > 1000, drops
