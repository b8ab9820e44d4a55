"""The fakes' injected faults, over real UDP: an autopilot reset, a late power-on, and radio
links that lose, delay and duplicate datagrams."""

from __future__ import annotations

import time

import pytest
from fakes_util import Client, fakes
from pymavlink import mavutil

# Live: real processes or sockets on 127.0.0.1, on their clocks (run one at a time).
pytestmark = pytest.mark.e2e

M = mavutil.mavlink


def drain(c: Client, types, seconds: float) -> list:
    """Every message of `types` the client receives within `seconds` wall seconds."""
    out, deadline = [], time.monotonic() + seconds
    while time.monotonic() < deadline:
        msg = c.conn.recv_match(type=types, blocking=True, timeout=0.1)
        if msg is not None:
            out.append(msg)
    return out


@pytest.mark.slow  # over 4 s: make test stays under 3 min
def test_a_reset_autopilot_restarts_its_clock_and_streams_only_its_heartbeat():
    """Vehicle 1 resets at 6 s (down 1 s) into MANUAL; vehicle 2 keeps the fakes' time."""
    with fakes("--reboot", "1:6:MANUAL:1", vehicles=2, speedup=4) as (_, base):
        c, clock = Client(base), Client(base + 10, target=2)
        c.set_mode(15)
        c.interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10)
        clock.interval(M.MAVLINK_MSG_ID_SYSTEM_TIME, 10)
        while clock.recv("SYSTEM_TIME").time_boot_ms < 8000:  # past the reset
            pass
        before = drain(c, "GLOBAL_POSITION_INT", 0.5)
        assert before and all(m.time_boot_ms <= 6000 for m in before)  # then it forgot us
        c.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        hb = c.recv("HEARTBEAT", timeout=5)
        assert hb is not None and hb.custom_mode == 0  # MANUAL, as asked
        assert not drain(c, "GLOBAL_POSITION_INT", 1.0)  # only its heartbeat, until asked
        c.interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10)
        after = c.recv("GLOBAL_POSITION_INT")
        now = drain(clock, "SYSTEM_TIME", 0.3)[-1].time_boot_ms  # the newest, not a queued one
        # Booted at 7 s of the fakes (the clock was read up to 0.3 s = 1.2 s of sim time later).
        assert -500 < (now - 7000) - after.time_boot_ms < 2000


def test_a_vehicle_powered_on_late_is_silent_until_then_and_its_clock_starts_then():
    with fakes("--power-on", "2:8", vehicles=2, speedup=4) as (_, base):
        early, late = Client(base), Client(base + 10, target=2)
        early.interval(M.MAVLINK_MSG_ID_SYSTEM_TIME, 10)
        assert late.recv("HEARTBEAT", timeout=1.0) is None
        while early.recv("SYSTEM_TIME").time_boot_ms < 8500:
            late.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        late.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        late.interval(M.MAVLINK_MSG_ID_SYSTEM_TIME, 10)
        assert late.recv("SYSTEM_TIME").time_boot_ms < 3000


def test_a_lossy_downlink_loses_about_its_share_and_the_uplink_stays_clean():
    with fakes("--link", "1:down:loss=0.5", speedup=4) as (_, base):
        c = Client(base)
        c.interval(M.MAVLINK_MSG_ID_SYSTEM_TIME, 50)  # may need a retry: ACKs are lost too
        got = drain(c, "SYSTEM_TIME", 2.5)
        span = (got[-1].time_boot_ms - got[0].time_boot_ms) / 1000
        share = len(got) / (50 * span)
        assert 0.35 < share < 0.65, share


def test_latency_delays_both_ways_in_simulation_time_and_duplicates_repeat_datagrams():
    with fakes("--link", "all:both:latency=0.4", speedup=2) as (_, base):
        c = Client(base)
        c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)  # peer known
        start = time.monotonic()
        c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SYSTEM_TIME, 1e5)
        assert time.monotonic() - start >= 0.38  # 0.4 s of sim time each way at speed-up 2
    with fakes("--link", "1:down:duplicate=0.9", speedup=4) as (_, base):
        c = Client(base)
        c.interval(M.MAVLINK_MSG_ID_SYSTEM_TIME, 20)
        stamps = [m.time_boot_ms for m in drain(c, "SYSTEM_TIME", 1.5)]
        assert len(stamps) > 1.5 * len(set(stamps))


def test_a_mode_switch_after_guided_counts_from_the_vehicles_first_guided():
    """`--mode-at 1:+2:RTL` is a pilot's switch 2 s into the guided flight, however late the
    ground station put the vehicle in GUIDED (here past 4 s of sim time)."""
    with fakes("--mode-at", "1:+2:RTL", speedup=4) as (_, base):
        c = Client(base)
        c.interval(M.MAVLINK_MSG_ID_SYSTEM_TIME, 10)
        c.recv("SYSTEM_TIME", cond=lambda m: m.time_boot_ms > 4000)
        assert c.recv("HEARTBEAT", timeout=2).custom_mode == 12  # still LOITER: not guided yet
        c.set_mode(15)
        guided_at = c.recv("SYSTEM_TIME").time_boot_ms
        now, mode = guided_at, 15
        while mode != 11 and now - guided_at < 8000:
            msg = c.recv(["SYSTEM_TIME", "HEARTBEAT"], timeout=2)
            if msg.get_type() == "SYSTEM_TIME":
                now = msg.time_boot_ms
            else:
                mode = msg.custom_mode
        assert mode == 11  # RTL, and no sooner than 2 s after GUIDED (heartbeats come at 1 Hz)
        assert 1700 <= now - guided_at <= 4000, now - guided_at
