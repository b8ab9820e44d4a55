"""The telemetry rules (fleet.link.sanity) and the updater that applies them: no I/O."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.link import geo, sanity
from fleet.link.rejections import REPORT_EVERY, BadData
from fleet.link.snapshot import telemetry
from fleet.link.state import StateUpdater, VehicleState
from fleet.records import EventKind

HOME = (-35.363261, 149.165230)
MAV = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def gpi(ms: int, east: float = 0.0, north: float = 0.0, **over):
    lat, lon = geo.LocalFrame(*HOME).to_geodetic(east, north)
    fields = dict(time_boot_ms=ms, lat=int(lat * 1e7), lon=int(lon * 1e7), alt=684000,
                  relative_alt=100000, vx=1500, vy=0, vz=0, hdg=0)
    fields.update(over)
    return MAV.global_position_int_encode(**fields)


@pytest.fixture
def updater():
    return StateUpdater(geo.LocalFrame(*HOME))


def flown(updater, seconds: int = 5) -> VehicleState:
    """A vehicle with `seconds` of good positions at 1 Hz, flying north at 15 m/s."""
    s = VehicleState(1)
    for k in range(seconds + 1):
        assert updater.apply(s, gpi(1000 * k, north=15.0 * k), float(k), float(k)) == k
    return s


def test_good_telemetry_passes_every_rule(updater):
    s = flown(updater)
    updater.apply(s, MAV.attitude_encode(5000, 0.2, 0.0, 0.1, 0, 0, 0), 5.0, 5.0)
    updater.apply(s, MAV.vfr_hud_encode(15.0, 15.0, 0, 45, 684.0, 0.0), 5.0, 5.0)
    assert s.rejected == 0 and updater.rejections == []
    assert s.north == pytest.approx(75.0, abs=0.5) and s.bank == 0.2 and s.airspeed == 15.0


@pytest.mark.parametrize("message, name, why", [
    (MAV.system_time_encode(0, 4294000000), "SYSTEM_TIME", "leapt"),
    (MAV.attitude_encode(0xFFFFFFFF, 0.0, 0.0, math.nan, 0, 0, 0), "ATTITUDE", "leapt"),
    (MAV.attitude_encode(5500, 0.0, 0.0, math.nan, 0, 0, 0), "ATTITUDE", "attitude"),
    (MAV.vfr_hud_encode(math.inf, 15.0, 0, 45, 684.0, 0.0), "VFR_HUD", "airspeed inf"),
    (MAV.vfr_hud_encode(-3.0, 15.0, 0, 45, 684.0, 0.0), "VFR_HUD", "airspeed -3"),
    (gpi(5500, lat=2**31 - 1, lon=2**31 - 1), "GLOBAL_POSITION_INT", "not on the Earth"),
    (gpi(5500, east=5000.0), "GLOBAL_POSITION_INT", "jumped"),
    (gpi(5500, east=200e3), "GLOBAL_POSITION_INT", "km from home"),
    (gpi(5500, north=80.0, relative_alt=-5_000_000), "GLOBAL_POSITION_INT", "altitude"),
    (gpi(5500, north=80.0, vx=30000), "GLOBAL_POSITION_INT", "ground speed"),
    (gpi(4000000000, north=80.0), "GLOBAL_POSITION_INT", "leapt"),
    (MAV.named_value_float_encode(5500, b"FIELD", math.nan), "NAMED_VALUE_FLOAT", "reading"),
])
def test_a_wild_reading_is_dropped_whole_and_counted(updater, message, name, why):
    s = flown(updater)
    before = (s.east, s.north, s.yaw, s.bank, s.airspeed, s.t_position, s.field_value)
    assert updater.apply(s, message, 5.5, 5.5) is None  # no vehicle time for the clock
    assert s.rejected == 1
    [(state, dropped, reason)] = updater.rejections
    assert state is s and dropped == name and why in reason
    after = (s.east, s.north, s.yaw, s.bank, s.airspeed, s.t_position, s.field_value)
    assert after == pytest.approx(before, nan_ok=True)
    snap = telemetry([s], 6.0)
    assert all(math.isfinite(x) for x in (*snap.positions[0], snap.headings[0], snap.speeds[0]))


def test_a_reboot_restarts_the_clock_and_is_no_leap_or_jump(updater):
    s = flown(updater)
    assert updater.apply(s, gpi(200, north=80.0), 6.0, 6.0) == pytest.approx(0.2)
    assert s.rebooted and s.rejected == 0


def test_after_a_long_silence_the_clock_and_the_position_may_move_on(updater):
    """45 s without positions (a drop-out): 45 s of vehicle time and 675 m are fine."""
    s = flown(updater)
    assert updater.apply(s, gpi(50000, north=75.0 + 675.0), 50.0, 50.0) == 50.0
    assert s.rejected == 0


def test_the_first_position_and_a_glitch_after_its_time_are_judged_fairly():
    assert sanity.jump(10.0, 0.0, math.nan, math.nan, 1.0) is None  # no last position
    assert sanity.jump(5000.0, 0.0, 0.0, 0.0, 40.0) is None  # 125 m/s for 40 s: possible
    assert "jumped" in sanity.jump(5000.0, 0.0, 0.0, 0.0, 1.0)
    assert sanity.leap(10.0, math.nan, 0.0, math.nan) is None
    assert "leapt" in sanity.leap(100.0, 10.0, 20.0, 10.0)


def test_dropped_readings_are_reported_once_then_summed_per_period():
    bad, s = BadData(), VehicleState(4)
    first = bad.report([(s, "VFR_HUD", "airspeed inf")] * 3, 10.0)
    assert [e.kind for e in first] == [EventKind.BAD_DATA]
    assert first[0].text == "vehicle 4: dropped VFR_HUD (airspeed inf)" and first[0].vehicle == 4
    assert bad.report([(s, "VFR_HUD", "airspeed inf")], 10.0 + REPORT_EVERY / 2) == []
    [later] = bad.report([(s, "VFR_HUD", "airspeed inf")], 10.0 + REPORT_EVERY)
    assert later.text.endswith(f"(3 more dropped in the last {REPORT_EVERY:.0f} s)")
