"""What the link knows of each vehicle, updated from its telemetry.

`VehicleState` is the latest of everything per system id, and `StateUpdater` applies each
message to it; fleet.link.snapshot gathers the states into the arrays of a control tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.link import geo, sanity

NAN = float("nan")
_radians = math.radians
_GPI = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
_ATTITUDE = mavlink.MAVLINK_MSG_ID_ATTITUDE
_VFR_HUD = mavlink.MAVLINK_MSG_ID_VFR_HUD
_SYSTEM_TIME = mavlink.MAVLINK_MSG_ID_SYSTEM_TIME
_EXTENDED_SYS_STATE = mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE
MAX_LANDED_STATE = mavlink.MAV_LANDED_STATE_LANDING  # 0 undefined .. 4 landing


@dataclass
class VehicleState:
    """The latest telemetry of one vehicle. NaN marks what has not been received yet.

    Times named ``t_*`` are the vehicle's own clock (time_boot_ms, seconds); times named
    ``seen_*`` are the link's mission clock (vehicle time scale, seconds since the link
    started), comparable across vehicles; ``wall_*`` are monotonic wall seconds.

    Attributes:
        sysid: MAVLink system id.
        component: component id of its autopilot.
        east, north: metres ENU around the mission origin (GLOBAL_POSITION_INT); `position`
            gives them as a (2,) array.
        altitude: metres above home (relative_alt).
        v_east, v_north: m/s ENU over ground (GLOBAL_POSITION_INT vx, vy); `velocity` (2,).
        yaw: radians, NED yaw psi (clockwise from North), from GLOBAL_POSITION_INT hdg or
            ATTITUDE yaw, whichever is newer; `heading` gives it as the paper's alpha.
        bank: radians, ATTITUDE roll (positive right wing down).
        groundspeed, airspeed: m/s (VFR_HUD).
        wind_east, wind_north: m/s ENU, the wind the autopilot estimates (ArduPlane's WIND);
            seen_wind: mission-clock time it arrived, seconds.
        mode: Plane mode name ("" until the first heartbeat); custom_mode its number.
        armed: SAFETY_ARMED set in the last heartbeat.
        system_status: its MAV_STATE in the last heartbeat (-1 before the first).
        landed_state: its MAV_LANDED_STATE in the last EXTENDED_SYS_STATE (0, undefined, before
            the first or when it reports no such state).
        field_value: last NAMED_VALUE_FLOAT "FIELD" reading, field units; t_field its time.
        t_position, t_heading: vehicle time of the position and heading, seconds.
        seen_position, seen_field: mission-clock time they arrived, seconds.
        wall_position: monotonic wall time the position arrived, seconds.
        stamp_position: the tlog timestamp of the round that read the position, integer
            microseconds since the epoch (0 before the first): a report's age at a control tick
            is measured against it, exactly as a replay of the tlog measures it.
        seen_heartbeat: mission-clock time of the last heartbeat, seconds.
        seen: mission-clock time of its last packet of any kind, seconds.
        alive: anything heard from it within the last 3 s of vehicle time.
        rebooted: its time_boot_ms restarted since the link last said so.
        packets: good packets received from it.
        rejected: readings dropped by fleet.link.sanity's rules.
    """

    sysid: int
    component: int = 1
    east: float = NAN
    north: float = NAN
    altitude: float = NAN
    v_east: float = NAN
    v_north: float = NAN
    yaw: float = NAN
    bank: float = NAN
    groundspeed: float = NAN
    airspeed: float = NAN
    wind_east: float = NAN
    wind_north: float = NAN
    seen_wind: float = NAN
    mode: str = ""
    custom_mode: int = -1
    armed: bool = False
    system_status: int = -1
    landed_state: int = 0
    field_value: float = NAN
    t_field: float = NAN
    t_position: float = NAN
    t_heading: float = NAN
    seen_position: float = NAN
    seen_field: float = NAN
    wall_position: float = NAN
    stamp_position: int = 0
    seen_heartbeat: float = NAN
    seen: float = NAN
    alive: bool = False
    rebooted: bool = False
    packets: int = 0
    rejected: int = 0

    @property
    def position(self) -> np.ndarray:
        """(2,) metres ENU (east, north)."""
        return np.array((self.east, self.north))

    @property
    def velocity(self) -> np.ndarray:
        """(2,) m/s ENU over ground."""
        return np.array((self.v_east, self.v_north))

    @property
    def heading(self) -> float:
        """Radians, the paper's alpha (CCW from East) in (-pi, pi]."""
        return geo.yaw_to_alpha(self.yaw)


class StateUpdater:
    """Applies telemetry messages to vehicle states (no I/O); one per link.

    Runs for every packet (N vehicles x 80 Hz), so it only stores numbers: the frame
    conversions that need numpy happen once per snapshot, over all vehicles, in `telemetry`.
    Every field it stores passes fleet.link.sanity's rules first; a message that breaks one
    is dropped whole, counted in the state's `rejected` and listed in `rejections` (the state,
    the message name and why) for the link to report and clear.

    Args:
        frame: the mission's local frame (geodetic -> ENU); None while it is not known (then
            positions cannot be applied).
    """

    def __init__(self, frame: geo.LocalFrame | None) -> None:
        self.frame = frame
        self.stamp = 0  # tlog microseconds of the round being applied (set by the reader)
        self.rejections: list[tuple[VehicleState, str, str]] = []

    def _reject(self, s: VehicleState, name: str, why: str) -> None:
        s.rejected += 1
        self.rejections.append((s, name, why))

    def apply(self, s: VehicleState, m, seen: float, wall: float) -> float | None:
        """Apply the pymavlink telemetry message `m` (GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD,
        NAMED_VALUE_FLOAT, WIND; others are ignored) seen at mission time `seen` and monotonic
        `wall` seconds. Returns the vehicle time (s) it reports for the vehicle clock:
        positions, which stream fastest, and SYSTEM_TIME do (unless dropped); else None."""
        kind = m.get_type()
        if kind == "GLOBAL_POSITION_INT":
            return self.position(s, m, seen, wall)
        if kind == "ATTITUDE":
            self.attitude(s, m, seen)
        elif kind == "VFR_HUD":
            self.vfr_hud(s, m)
        elif kind == "NAMED_VALUE_FLOAT":
            self.named_value(s, m, seen)
        elif kind == "SYSTEM_TIME":
            return self.system_time(s, m.time_boot_ms, seen)
        elif kind == "EXTENDED_SYS_STATE":
            self.landed(s, m.landed_state)
        elif kind == "WIND":
            self.wind(s, m.direction, m.speed, seen)
        return None

    def wind(self, s: VehicleState, direction: float, speed: float, seen: float) -> None:
        """WIND (ardupilotmega 168): the direction the wind comes from (degrees clockwise from
        North, as ArduPlane's atan2(-wind.y, -wind.x)) and its speed, m/s."""
        why = sanity.wind(direction, speed)
        if why is not None:
            self._reject(s, "WIND", why)
            return
        d = _radians(direction)
        s.wind_east, s.wind_north = -speed * math.sin(d), -speed * math.cos(d)
        s.seen_wind = seen

    def landed(self, s: VehicleState, landed_state: int) -> None:
        """EXTENDED_SYS_STATE's landed_state (a MAV_LANDED_STATE)."""
        if 0 <= landed_state <= MAX_LANDED_STATE:
            s.landed_state = landed_state
        else:
            self._reject(s, "EXTENDED_SYS_STATE", f"landed_state {landed_state} is none")

    def apply_fields(self, s: VehicleState, msgid: int, values: tuple, seen: float,
                     wall: float) -> float | None:
        """The same as `apply` for the fields of a message decoded by the link's fast path
        (fleet.link.codec.FAST_MESSAGES, in wire order)."""
        if msgid == _GPI:
            return self.position_fields(s, values, seen, wall)
        if msgid == _ATTITUDE:
            self.attitude_fields(s, values, seen)
        elif msgid == _VFR_HUD:
            self.vfr_hud_fields(s, values)
        elif msgid == _SYSTEM_TIME:
            return self.system_time(s, values[1], seen)
        elif msgid == _EXTENDED_SYS_STATE:
            self.landed(s, values[1])  # wire order: vtol_state, landed_state
        return None

    def system_time(self, s: VehicleState, time_boot_ms: int, seen: float) -> float | None:
        """SYSTEM_TIME's time_boot_ms: the vehicle time (s) it reports, None when dropped."""
        t = time_boot_ms * 1e-3
        why = sanity.leap(t, s.t_position, seen, s.seen_position)
        if why is not None:
            self._reject(s, "SYSTEM_TIME", why)
            return None
        return t

    def position(self, s: VehicleState, m, seen: float, wall: float) -> float | None:
        """GLOBAL_POSITION_INT (a pymavlink message): see position_fields."""
        return self.position_fields(s, (m.time_boot_ms, m.lat, m.lon, m.alt, m.relative_alt,
                                        m.vx, m.vy, m.vz, m.hdg), seen, wall)

    def position_fields(self, s: VehicleState, values: tuple, seen: float,
                        wall: float) -> float | None:
        """GLOBAL_POSITION_INT fields in wire order (time_boot_ms, lat, lon, alt, relative_alt,
        vx, vy, vz, hdg): position, altitude, velocity and (if newer) heading. Returns its
        vehicle time (s), None when dropped."""
        t_ms, lat, lon, _, relative_alt, vx, vy, _, hdg = values
        t = t_ms * 1e-3
        lat, lon = lat * 1e-7, lon * 1e-7
        last_t = s.t_position
        why = sanity.leap(t, last_t, seen, s.seen_position)
        if why is None:
            east, north = self.frame.to_enu(lat, lon) if abs(lat) <= 90 else (NAN, NAN)
            altitude, v_east, v_north = relative_alt * 1e-3, vy * 1e-2, vx * 1e-2
            why = (sanity.position(lat, lon, east, north, altitude, v_east, v_north)
                   or sanity.jump(east, north, s.east, s.north, t - last_t))
        if why is not None:
            self._reject(s, "GLOBAL_POSITION_INT", why)
            return None
        s.east, s.north, s.altitude = east, north, altitude
        s.v_east, s.v_north = v_east, v_north
        if t < last_t - 1.0:  # the vehicle rebooted: its clock restarted
            s.t_heading = NAN
            s.rebooted = True
        s.t_position, s.seen_position, s.wall_position = t, seen, wall
        s.stamp_position = self.stamp
        if hdg != 65535 and not t < s.t_heading:
            s.yaw = _radians(hdg * 1e-2)
            s.t_heading = t
        return t

    def attitude(self, s: VehicleState, m, seen: float) -> None:
        """ATTITUDE (a pymavlink message): see attitude_fields."""
        self.attitude_fields(s, (m.time_boot_ms, m.roll, m.pitch, m.yaw), seen)

    def attitude_fields(self, s: VehicleState, values: tuple, seen: float) -> None:
        """ATTITUDE fields in wire order (time_boot_ms, roll, pitch, yaw, ...): bank and (if
        newer) heading."""
        t = values[0] * 1e-3
        why = (sanity.leap(t, s.t_position, seen, s.seen_position)
               or sanity.attitude(values[1], values[2], values[3]))
        if why is not None:
            self._reject(s, "ATTITUDE", why)
            return
        s.bank = values[1]
        if not t < s.t_heading:
            s.yaw = values[3]
            s.t_heading = t

    def vfr_hud(self, s: VehicleState, m) -> None:
        """VFR_HUD (a pymavlink message): see vfr_hud_fields."""
        self.vfr_hud_fields(s, (m.airspeed, m.groundspeed))

    def vfr_hud_fields(self, s: VehicleState, values: tuple) -> None:
        """VFR_HUD fields in wire order (airspeed, groundspeed, ...): the speeds, m/s."""
        why = sanity.speeds(values[0], values[1])
        if why is not None:
            self._reject(s, "VFR_HUD", why)
            return
        s.airspeed, s.groundspeed = values[0], values[1]

    def named_value(self, s: VehicleState, m, seen: float) -> None:
        """NAMED_VALUE_FLOAT "FIELD": the vehicle's own field reading."""
        name = m.name.rstrip("\x00") if isinstance(m.name, str) else m.name.decode().rstrip("\x00")
        if name != "FIELD":
            return
        t = m.time_boot_ms * 1e-3
        why = (sanity.leap(t, s.t_position, seen, s.seen_position)
               or sanity.reading(m.value))
        if why is not None:
            self._reject(s, "NAMED_VALUE_FLOAT", why)
            return
        s.field_value = m.value
        s.t_field = t
        s.seen_field = seen
