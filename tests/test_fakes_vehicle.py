"""Parameters, takeoff from the ground, scheduled faults and the vehicle-side field sensor."""

from __future__ import annotations

import json
import math
import time

import pytest
from fakes_util import Client, fakes
from pymavlink import mavutil

from fakes import params

# Live: real processes or sockets on 127.0.0.1, on their clocks (run one at a time).
pytestmark = pytest.mark.e2e

M = mavutil.mavlink
TAKEOFF = 13


def test_param_list_returns_every_parameter_with_count_and_index():
    with fakes(vehicles=2, speedup=2) as (_, base):
        c = Client(base + 10, target=2)
        c.mav.param_request_list_send(2, 1)
        names = [params.NAMES[k] for k in params.visible("4.5")]  # the default generation's
        assert "SYSID_ENFORCE" in names and "MAV_GCS_SYSID" not in names
        got = {}
        while len(got) < len(names):
            m = c.recv("PARAM_VALUE", timeout=5)
            assert m is not None, f"only {len(got)} of {len(names)} parameters"
            assert m.param_count == len(names)
            got[m.param_index] = m
        assert sorted(got) == list(range(len(names)))
        assert [got[k].param_id for k in range(len(names))] == names
        by_name = {m.param_id: m.param_value for m in got.values()}
        assert by_name["SYSID_THISMAV"] == 2 and by_name["WP_LOITER_RAD"] == 60
        c.mav.param_request_read_send(2, 1, b"TKOFF_ALT", -1)
        read = c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "TKOFF_ALT")
        assert read.param_index == names.index("TKOFF_ALT")


def test_param_set_is_echoed_and_takes_effect():
    with fakes(vehicles=1, speedup=20) as (_, base):
        c = Client(base)
        c.interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10)
        c.mav.param_set_send(1, 1, b"WP_LOITER_RAD", 120.0, M.MAV_PARAM_TYPE_INT16)
        echo = c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "WP_LOITER_RAD")
        assert echo.param_value == 120.0 and echo.param_type == M.MAV_PARAM_TYPE_INT16
        # GUIDED re-centres where it begins; the circle there has the new radius.
        c.set_mode(15)
        centre = c.recv("GLOBAL_POSITION_INT")
        tail = c.collect("GLOBAL_POSITION_INT", 80.0)[-100:]
        k = 6378137.0 * math.pi / 180 / 1e7
        d = [math.hypot((m.lat - centre.lat) * k,
                        (m.lon - centre.lon) * k * math.cos(math.radians(m.lat / 1e7)))
             for m in tail]
        assert all(abs(x - 120.0) < 15.0 for x in d), (min(d), max(d))


def test_on_ground_aircraft_take_off_in_takeoff_mode_when_armed_and_climb_to_tkoff_alt():
    with fakes("--on-ground", vehicles=1, speedup=10) as (_, base):
        c = Client(base)
        hb = c.recv("HEARTBEAT")
        assert hb.custom_mode == 0 and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        c.interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10)
        c.set_mode(TAKEOFF)
        assert c.recv("GLOBAL_POSITION_INT").relative_alt == 0
        ack = c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        track = c.collect("GLOBAL_POSITION_INT", 25.0)
        assert track[-1].relative_alt == 50000  # TKOFF_ALT, metres -> mm
        assert all(b.relative_alt >= a.relative_alt for a, b in zip(track, track[1:], strict=False))
        hb = c.recv("HEARTBEAT", cond=lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        assert hb.custom_mode == TAKEOFF and hb.system_status == M.MAV_STATE_ACTIVE
        refused = c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
        assert refused.result == M.MAV_RESULT_FAILED  # no disarming in flight without force


def test_faulted_vehicle_goes_silent_and_comes_back_while_others_keep_talking():
    with fakes("--fault", "2:4:8", vehicles=2, speedup=4) as (_, base):
        healthy, faulty = Client(base), Client(base + 10, target=2)
        for c in (healthy, faulty):
            c.interval(M.MAVLINK_MSG_ID_SYSTEM_TIME, 10)
        seen = []
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            m = healthy.recv("SYSTEM_TIME")
            if m.time_boot_ms > 11000:
                break
            f = faulty.conn.recv_match(type="SYSTEM_TIME", blocking=False)
            while f is not None:
                seen.append(f.time_boot_ms)
                f = faulty.conn.recv_match(type="SYSTEM_TIME", blocking=False)
        assert any(t < 4000 for t in seen) and any(t >= 8000 for t in seen)
        assert not any(4000 < t < 8000 for t in seen)


def test_field_sensor_sends_named_value_float_field():
    spec = {"model": "gaussian", "peak": 2.0, "centre": [0, 0],
            "covariance": [[500.0**2, 0], [0, 500.0**2]]}
    with fakes("--field", json.dumps(spec), "--start", "300,400,100,0", vehicles=1,
               speedup=2) as (_, base):
        c = Client(base)
        c.interval(M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT, 5)
        c.interval(M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 5)
        value = c.recv("NAMED_VALUE_FLOAT", cond=lambda m: m.name == "FIELD")
        pos = c.recv("LOCAL_POSITION_NED")
        r2 = pos.x**2 + pos.y**2
        assert value.value == pytest.approx(2.0 * math.exp(-r2 / (2 * 500.0**2)), rel=0.01)
