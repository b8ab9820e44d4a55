"""GUIDED turning as ArduPlane does it: a forced bank from SET_ATTITUDE_TARGET, a 3 s dead-man."""

from __future__ import annotations

import math
import time

import pytest
from fakes_util import Client, G, Repeater, fakes, unwrapped_yaw_rate
from pymavlink import mavutil

# Live: real processes or sockets on 127.0.0.1, on their clocks (run one at a time).
pytestmark = pytest.mark.e2e

M = mavutil.mavlink
GUIDED, LOITER = 15, 12
V = 15.0


def _guided(c: Client) -> None:
    c.interval(M.MAVLINK_MSG_ID_ATTITUDE, 20)
    c.interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 20)
    c.set_mode(GUIDED)


def test_constant_bank_turns_at_g_tan_phi_over_v_within_2_percent():
    phi = math.radians(25)
    with fakes(vehicles=1, speedup=4) as (_, base):
        c = Client(base)
        _guided(c)
        with Repeater(lambda: c.attitude_target(phi), 0.05):
            c.collect("ATTITUDE", 2.5)  # the 0.3 s roll lag settles
            samples = c.collect("ATTITUDE", 4.0)
        assert all(abs(m.roll - phi) < 1e-3 for m in samples)
        rate = unwrapped_yaw_rate(samples)
        assert rate == pytest.approx(G * math.tan(phi) / V, rel=0.02)


def test_forced_bank_is_clamped_to_roll_limit_and_param_changes_it():
    with fakes(vehicles=1, speedup=4) as (_, base):
        c = Client(base)
        c.mav.param_set_send(1, 1, b"ROLL_LIMIT_DEG", 15.0, M.MAV_PARAM_TYPE_REAL32)
        echo = c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "ROLL_LIMIT_DEG")
        assert echo.param_value == 15.0
        _guided(c)
        with Repeater(lambda: c.attitude_target(math.radians(40)), 0.05):
            c.collect("ATTITUDE", 2.5)
            samples = c.collect("ATTITUDE", 3.0)
        assert all(abs(math.degrees(m.roll) - 15.0) < 0.1 for m in samples)
        assert unwrapped_yaw_rate(samples) == pytest.approx(
            G * math.tan(math.radians(15)) / V, rel=0.02)


@pytest.mark.slow  # over 4 s: make test stays under 3 min
def test_stopping_the_commands_makes_the_aircraft_loiter_at_its_guided_point_after_3_s():
    phi = math.radians(-30)
    with fakes(vehicles=1, speedup=10) as (_, base):
        c = Client(base)
        c.interval(M.MAVLINK_MSG_ID_ATTITUDE, 20)
        c.interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 20)
        c.set_mode(GUIDED)
        point = c.recv("GLOBAL_POSITION_INT")
        with Repeater(lambda: c.attitude_target(phi), 0.01):
            c.collect("ATTITUDE", 3.0)
        last_sent = c.recv("ATTITUDE").time_boot_ms / 1000.0  # no command after this
        after = c.collect(["ATTITUDE", "GLOBAL_POSITION_INT"], 60.0)
        att = [m for m in after if m.get_type() == "ATTITUDE"]
        held = [m.roll for m in att if m.time_boot_ms / 1000.0 < last_sent + 2.9]
        released = [m.roll for m in att if m.time_boot_ms / 1000.0 > last_sent + 3.3]
        assert held and all(abs(r - phi) < 0.01 for r in held)
        assert max(abs(r - phi) for r in released[:20]) > math.radians(5)
        # Clockwise loiter of WP_LOITER_RAD = 60 m around the point where GUIDED began.
        tail = [m for m in after if m.get_type() == "GLOBAL_POSITION_INT"][-200:]
        k = 6378137.0 * math.pi / 180 / 1e7
        d = [math.hypot((m.lat - point.lat) * k,
                        (m.lon - point.lon) * k * math.cos(math.radians(m.lat / 1e7)))
             for m in tail]
        assert all(abs(x - 60.0) < 10.0 for x in d), (min(d), max(d))
        assert all(m.roll > 0 for m in att[-100:])
        assert c.recv("HEARTBEAT").custom_mode == GUIDED


@pytest.mark.slow  # over 4 s: make test stays under 3 min
def test_attitude_targets_are_ignored_outside_guided():
    with fakes(vehicles=1, speedup=10) as (_, base):
        c = Client(base)
        c.interval(M.MAVLINK_MSG_ID_ATTITUDE, 20)
        steady = c.collect("ATTITUDE", 40.0)[-1].roll  # settled on its loiter circle
        with Repeater(lambda: c.attitude_target(math.radians(-40)), 0.01):
            samples = c.collect("ATTITUDE", 3.0)
        assert all(abs(m.roll - steady) < math.radians(3) for m in samples)
        assert c.recv("HEARTBEAT").custom_mode == LOITER


def test_yaw_from_quaternion_mask_counts_as_a_violation():
    with fakes(vehicles=1, speedup=4) as (_, base):
        c = Client(base)
        _guided(c)
        c.attitude_target(0.0, type_mask=195, yaw_rate=0.2)
        text = c.recv("STATUSTEXT", cond=lambda m: "yaw from q" in m.text)
        assert text is not None and "195" in text.text
        assert c.recv("NAMED_VALUE_INT", cond=lambda m: m.name == "ATT_VIOL").value == 1


def test_rate_profile_takes_body_yaw_rate_directly():
    with fakes("--profile", "rate", vehicles=1, speedup=4) as (_, base):
        c = Client(base)
        _guided(c)
        with Repeater(lambda: c.attitude_target(0.0, type_mask=195, yaw_rate=-0.15), 0.05):
            c.collect("ATTITUDE", 1.0)
            samples = c.collect("ATTITUDE", 3.0)
        assert unwrapped_yaw_rate(samples) == pytest.approx(-0.15, rel=0.02)


def test_guided_change_heading_turns_onto_the_heading():
    with fakes(vehicles=1, speedup=10) as (_, base):
        c = Client(base)
        _guided(c)
        ack = c.command(M.MAV_CMD_GUIDED_CHANGE_HEADING, M.HEADING_TYPE_HEADING, 270.0, 5.0)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            m = c.recv("ATTITUDE")
            if abs(math.degrees(m.yaw) % 360 - 270) < 1.0 and abs(m.roll) < 0.02:
                break
        else:
            raise AssertionError("never settled on heading 270")
        bad = c.command(M.MAV_CMD_GUIDED_CHANGE_HEADING, M.HEADING_TYPE_HEADING, 400.0)
        assert bad.result == M.MAV_RESULT_DENIED
