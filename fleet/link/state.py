"""What the link knows of each vehicle, updated from its telemetry.

`VehicleState` is the latest of everything per system id; `Telemetry` is the batch the station
reads each control tick, as numpy arrays over the vehicles asked for.
"""

from __future__ import annotations

import functools
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.link import geo, sanity
from fleet.records import LinkFrame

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


@dataclass(frozen=True)
class Telemetry:
    """The latest state of a set of vehicles as arrays, for one control tick.

    Attributes:
        t: mission-clock time of the snapshot, seconds of vehicle time.
        ids: (N,) int system ids.
        positions: (N, 2) metres ENU.  altitudes: (N,) metres above home.
        headings: (N,) radians alpha.  speeds: (N,) m/s (airspeed, else ground speed).
        values: (N,) FIELD readings (NaN if none).  age: (N,) seconds of vehicle time since
            the position arrived.  alive: (N,) bool.  modes: (N,) int HEARTBEAT custom_mode
            (fleet.link.protocol.PlaneMode; -1 before the first heartbeat).
        velocities: (N, 2) m/s ENU over ground.  stamps: (N,) int64 tlog microseconds of the
            positions' arrival (VehicleState.stamp_position).
        heard: (N,) mission-clock seconds of the last packet of any kind (VehicleState.seen).
        silence: (N,) heard less the position's arrival, seconds (NaN before a position): how
            long the vehicle has been heard without a position.
        armed: (N,) bool.  landed: (N,) int MAV_LANDED_STATE (VehicleState.landed_state).
        status: (N,) int MAV_STATE of the last heartbeat (-1 before the first).
        walls: (N,) monotonic wall seconds the positions arrived (VehicleState.wall_position).
        read_at: (N,) mission-clock seconds the FIELD readings arrived (VehicleState.seen_field).
        reported: (N,) the positions' own times, the vehicle's clock (VehicleState.t_position).
    """

    t: float
    ids: np.ndarray
    positions: np.ndarray
    altitudes: np.ndarray
    headings: np.ndarray
    speeds: np.ndarray
    values: np.ndarray
    age: np.ndarray
    alive: np.ndarray
    modes: np.ndarray
    velocities: np.ndarray | None = None
    stamps: np.ndarray | None = None
    heard: np.ndarray | None = None
    silence: np.ndarray | None = None
    armed: np.ndarray | None = None
    landed: np.ndarray | None = None
    status: np.ndarray | None = None
    walls: np.ndarray | None = None
    read_at: np.ndarray | None = None
    reported: np.ndarray | None = None


def speed_estimate(airspeed, groundspeed, v_east, v_north) -> np.ndarray:
    """Best airspeed estimate for turn planning, m/s, elementwise: VFR_HUD's airspeed, else its
    ground speed, else the ground speed of GLOBAL_POSITION_INT (v_east, v_north), else 0. NaN
    (not received yet) counts as missing."""
    ground = np.hypot(v_east, v_north)
    return np.where(airspeed > 0, airspeed,
                    np.where(groundspeed > 0, groundspeed, np.where(ground > 0, ground, 0.0)))


@functools.lru_cache(maxsize=64)
def _doubles(count: int) -> Callable[..., bytes]:
    """struct's packer of `count` float64s: it turns Python numbers into one buffer several
    times faster than numpy's conversion of a list (which checks every item's type first)."""
    return struct.Struct(f"{count}d").pack


def _table(rows: list, n: int, width: int) -> np.ndarray:
    """(n, width) float64 of the flat list `rows` (numbers, bools as 0/1)."""
    return np.frombuffer(_doubles(n * width)(*rows), dtype=float).reshape(n, width)


def best_speeds(states: list[VehicleState]) -> np.ndarray:
    """(N,) speed_estimate of each state, m/s."""
    rows: list = []
    add = rows.extend
    for s in states:
        add((s.airspeed, s.groundspeed, s.v_east, s.v_north))
    a = _table(rows, len(states), 4)
    return speed_estimate(a[:, 0], a[:, 1], a[:, 2], a[:, 3])


def telemetry(states: list[VehicleState], t: float) -> Telemetry:
    """Gather `states` into a `Telemetry` snapshot at mission time `t` (seconds)."""
    # This runs every control tick over every vehicle: one pass reads the attributes into one
    # flat list, struct converts it in one call, the rest is numpy over columns. The stamps go
    # through float64 exactly: tlog microseconds stay below 2**53 until the year 2255.
    rows: list = []
    add = rows.extend
    for s in states:
        add((s.sysid, s.east, s.north, s.altitude, s.yaw, s.airspeed, s.groundspeed, s.v_east,
             s.v_north, s.field_value, s.seen_position, s.alive, s.custom_mode, s.stamp_position,
             s.seen, s.armed, s.landed_state, s.system_status, s.wall_position, s.seen_field,
             s.t_position))
    (sysid, east, north, altitude, yaw, airspeed, groundspeed, v_east, v_north, value, seen_at,
     alive, mode, stamp, heard, armed, landed, status, wall, read_at, reported
     ) = _table(rows, len(states), 21).T.copy()  # one contiguous row per column
    return Telemetry(
        t=t, ids=sysid.astype(int), positions=np.stack((east, north), axis=-1),
        altitudes=altitude, headings=geo.yaw_to_alpha(yaw),
        speeds=speed_estimate(airspeed, groundspeed, v_east, v_north), values=value,
        age=t - seen_at, alive=alive != 0, modes=mode.astype(int),
        velocities=np.stack((v_east, v_north), axis=-1), stamps=stamp.astype(np.int64),
        heard=heard, silence=heard - seen_at, armed=armed != 0, landed=landed.astype(int),
        status=status.astype(int), walls=wall, read_at=read_at, reported=reported)


def link_frame(states: list[VehicleState], t: float) -> LinkFrame:
    """Every vehicle's link state (alive, mode, armed) at mission time `t` (seconds), for the
    recording; the station and replay both log it."""
    return LinkFrame(
        t_vehicle=t,
        ids=np.array([s.sysid for s in states], dtype=int),
        alive=np.array([s.alive for s in states], dtype=bool),
        modes=tuple(s.mode for s in states),
        armed=np.array([s.armed for s in states], dtype=bool),
    )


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
        NAMED_VALUE_FLOAT; others are ignored) seen at mission time `seen` and monotonic `wall`
        seconds. Returns the vehicle time (s) it reports for the vehicle clock: positions, which
        stream fastest, and SYSTEM_TIME do (unless dropped); else None."""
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
        return None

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
