"""What a vehicle's telemetry may say: every field the station uses, checked before it is used.

A reading that breaks a rule is dropped (the vehicle's state keeps its last good values) and
counted; the rule it broke is its reason. The rules:

- numbers are finite;
- a position is on the Earth (|lat| <= 90, |lon| <= 180) and within MAX_RANGE of home, at an
  altitude in [MIN_ALTITUDE, MAX_ALTITUDE] above home, with a ground speed under MAX_SPEED;
- it moved no farther since the last good one than an aircraft at MAX_SPEED could in the
  vehicle time between them, plus JUMP_SLACK;
- airspeeds and ground speeds lie in [0, MAX_SPEED];
- a wind (WIND) blows from a direction in [-360, 360] degrees at a speed in [0, MAX_WIND];
- time_boot_ms never leaps forward by more than the mission time since the last good report
  allows (TIME_GAIN of it plus TIME_SLACK); running backwards is a reboot, which is allowed.

The controller therefore never sees NaN, infinity or a teleport.
"""

from __future__ import annotations

import math

MAX_RANGE = 100e3  # m from home
MIN_ALTITUDE, MAX_ALTITUDE = -1000.0, 20000.0  # m above home
MAX_SPEED = 150.0  # m/s, over ground or through the air: well above any fixed wing of ours
JUMP_SLACK = 50.0  # m: GPS noise and the latency of one report
TIME_GAIN, TIME_SLACK = 1.5, 5.0  # a report may be this far ahead of the mission time elapsed
MAX_WIND = 80.0  # m/s: no small aircraft flies in more
_TWO_PI = 2 * math.pi


def leap(t: float, last_t: float, seen: float, last_seen: float) -> str | None:
    """Why vehicle time `t` (s) cannot follow `last_t` reported at mission time `last_seen`,
    seen now at `seen`; None when it can (a restart backwards is a reboot: it can)."""
    if 0.0 <= t - last_t <= TIME_SLACK:  # the usual report, just after the last one (NaN: no)
        return None
    if not math.isfinite(t):
        return f"time_boot_ms {t}"
    if math.isnan(last_t) or t < last_t:
        return None
    allowed = TIME_GAIN * max(seen - last_seen, 0.0) + TIME_SLACK
    if t - last_t > allowed:
        return f"time_boot_ms leapt {t - last_t:.0f} s ahead in {seen - last_seen:.1f} s"
    return None


def position(lat: float, lon: float, east: float, north: float, altitude: float,
             v_east: float, v_north: float) -> str | None:
    """Why a GLOBAL_POSITION_INT (degrees, metres ENU, metres above home, m/s) is no
    position of an aircraft of this mission; None when it may be."""
    if not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
        return f"lat/lon ({lat:.4f}, {lon:.4f}) not on the Earth"
    distance = math.hypot(east, north)
    if not distance <= MAX_RANGE:
        return f"position {distance / 1000:.0f} km from home"
    if not MIN_ALTITUDE <= altitude <= MAX_ALTITUDE:
        return f"altitude {altitude:.0f} m above home"
    if not math.hypot(v_east, v_north) <= MAX_SPEED:
        return f"ground speed {math.hypot(v_east, v_north):.0f} m/s"
    return None


def jump(east: float, north: float, last_east: float, last_north: float, dt: float
         ) -> str | None:
    """Why moving from (last_east, last_north) to (east, north) metres in dt s of vehicle time
    is impossible; None when an aircraft could (or there is no last position)."""
    if math.isnan(last_east) or dt < 0:
        return None
    moved = math.hypot(east - last_east, north - last_north)
    if moved > MAX_SPEED * dt + JUMP_SLACK:
        return f"position jumped {moved:.0f} m in {dt:.2f} s"
    return None


def attitude(roll: float, pitch: float, yaw: float) -> str | None:
    """Why an ATTITUDE (rad) is no attitude; None when it is one."""
    # NaN fails every comparison, inf the bound: one test per angle, no loop (40 Hz x N)
    if not (abs(roll) <= _TWO_PI and abs(pitch) <= _TWO_PI and abs(yaw) <= _TWO_PI):
        return f"attitude ({roll}, {pitch}, {yaw}) rad"
    return None


def speeds(airspeed: float, groundspeed: float) -> str | None:
    """Why a VFR_HUD's speeds (m/s) are no speeds of an aircraft; None when they may be."""
    if not (0.0 <= airspeed <= MAX_SPEED and 0.0 <= groundspeed <= MAX_SPEED):
        return f"airspeed {airspeed}, ground speed {groundspeed} m/s"
    return None


def reading(value: float) -> str | None:
    """Why a field reading is none; None when it is finite."""
    return None if math.isfinite(value) else f"field reading {value}"


def wind(direction: float, speed: float) -> str | None:
    """Why a WIND's direction (degrees) and speed (m/s) are no wind; None when they may be."""
    if not (abs(direction) <= 360.0 and 0.0 <= speed <= MAX_WIND):
        return f"wind {speed} m/s from {direction} deg"
    return None
