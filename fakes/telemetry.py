"""Outgoing telemetry: the fleet state turned into MAVLink messages, as ArduPlane sends them.

`Snapshot` converts the whole fleet's state to wire units in one vectorised pass per physics
step (only when something is due); the builders then pick one vehicle's values from plain lists.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fakes import aircraft as A
from fakes import wind as W
from fakes.geodesy import enu_to_geodetic

HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
SYS_STATUS = mavlink.MAVLINK_MSG_ID_SYS_STATUS
SYSTEM_TIME = mavlink.MAVLINK_MSG_ID_SYSTEM_TIME
GPS_RAW_INT = mavlink.MAVLINK_MSG_ID_GPS_RAW_INT
ATTITUDE = mavlink.MAVLINK_MSG_ID_ATTITUDE
LOCAL_POSITION_NED = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
GLOBAL_POSITION_INT = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
VFR_HUD = mavlink.MAVLINK_MSG_ID_VFR_HUD
NAMED_VALUE_FLOAT = mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT
HOME_POSITION = mavlink.MAVLINK_MSG_ID_HOME_POSITION
AUTOPILOT_VERSION = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
EXTENDED_SYS_STATE = mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE
WIND = mavlink.MAVLINK_MSG_ID_WIND

# ArduPilot streams every group at a low rate until asked (SRn_* defaults); 1 Hz here.
DEFAULT_INTERVAL_S: dict[int, float] = {
    HEARTBEAT: 1.0, SYS_STATUS: 1.0, SYSTEM_TIME: 1.0, GPS_RAW_INT: 1.0, ATTITUDE: 1.0,
    GLOBAL_POSITION_INT: 1.0, LOCAL_POSITION_NED: 1.0, VFR_HUD: 1.0, WIND: 1.0,
}
FIELD_DEFAULT_INTERVAL_S = 1.0

_MF = mavlink
_AUTO_MODES = (A.AUTO, A.RTL, A.LOITER, A.GUIDED, A.CIRCLE, A.TAKEOFF)
# ArduPlane 4.5.7 official (FIRMWARE_VERSION_TYPE_OFFICIAL = 255 in the low byte).
FLIGHT_SW_VERSION = (4 << 24) | (5 << 16) | (7 << 8) | 255
CAPABILITIES = (
    _MF.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | _MF.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | _MF.MAV_PROTOCOL_CAPABILITY_MISSION_INT | _MF.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | _MF.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | _MF.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET | _MF.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | _MF.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | _MF.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)
# GPS, gyro, accel, mag, baro, airspeed-less plane: the usual SITL health bits.
_SENSORS = 0x1 | 0x2 | 0x4 | 0x8 | 0x20 | 0x400 | 0x800 | 0x1000 | 0x8000 | 0x200000


def base_mode(mode: int, armed: bool) -> int:
    """HEARTBEAT base_mode as ArduPlane computes it (stick mixing on, its default)."""
    flags = _MF.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | _MF.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    if mode != A.MANUAL:
        flags |= _MF.MAV_MODE_FLAG_STABILIZE_ENABLED
    if mode in _AUTO_MODES:
        flags |= _MF.MAV_MODE_FLAG_GUIDED_ENABLED
    if armed:
        flags |= _MF.MAV_MODE_FLAG_SAFETY_ARMED
    return flags


class Snapshot:
    """The fleet's state in wire units, as Python lists indexed by vehicle."""

    def __init__(self, fleet: A.Fleet, home: tuple[float, float, float]):
        ve, vn = fleet.ground_velocity()
        lat, lon, alt = enu_to_geodetic(fleet.east, fleet.north, fleet.alt, home)
        v = fleet.airspeed()
        phi, psi, rate = fleet.phi, fleet.psi, fleet.psi_dot
        pitch = np.arcsin(np.clip(fleet.climb / np.maximum(v, 1.0), -1.0, 1.0))
        self.lat = np.round(lat * 1e7).astype(np.int64).tolist()
        self.lon = np.round(lon * 1e7).astype(np.int64).tolist()
        self.alt_mm = np.round(alt * 1000).astype(np.int64).tolist()
        self.rel_mm = np.round(fleet.alt * 1000).astype(np.int64).tolist()
        self.vx = np.round(vn * 100).astype(int).tolist()
        self.vy = np.round(ve * 100).astype(int).tolist()
        self.vz = np.round(-fleet.climb * 100).astype(int).tolist()
        self.hdg = (np.round(np.degrees(psi) * 100).astype(int) % 36000).tolist()
        self.cog = (np.round(np.degrees(np.arctan2(ve, vn)) * 100).astype(int) % 36000).tolist()
        self.roll = phi.tolist()
        self.pitch = pitch.tolist()
        self.yaw = A.wrap_pi(psi).tolist()
        # Body rates of a coordinated turn: p = phi_dot, q = psi_dot sin(phi), r = psi_dot cos(phi).
        self.p = fleet.phi_dot.tolist()
        self.q = (rate * np.sin(phi)).tolist()
        self.r = (rate * np.cos(phi)).tolist()
        self.airspeed = v.tolist()
        self.groundspeed = np.hypot(ve, vn).tolist()
        self.climb = fleet.climb.tolist()
        self.alt_msl = alt.tolist()
        self.north = fleet.north.tolist()
        self.east = fleet.east.tolist()
        self.up = fleet.alt.tolist()
        self.vn = vn.tolist()
        self.ve = ve.tolist()
        self.mode = fleet.mode.tolist()
        self.armed = fleet.armed.tolist()
        self.airborne = fleet.airborne.tolist()
        # WIND as ArduPlane sends its AHRS estimate: here the true wind (steady and gust).
        direction, speed = W.wind_message(fleet.wind.east, fleet.wind.north)
        self.wind_dir = direction.tolist()
        self.wind_speed = speed.tolist()


def build(msgid: int, mav, i: int, s: Snapshot, srv):
    """One message of type msgid for vehicle i, or None when the vehicle has nothing to say."""
    uptime = srv.uptime(i)
    ms = int(round(uptime * 1000))
    if msgid == GLOBAL_POSITION_INT:
        return mav.global_position_int_encode(ms, s.lat[i], s.lon[i], s.alt_mm[i], s.rel_mm[i],
                                              s.vx[i], s.vy[i], s.vz[i], s.hdg[i])
    if msgid == ATTITUDE:
        return mav.attitude_encode(ms, s.roll[i], s.pitch[i], s.yaw[i], s.p[i], s.q[i], s.r[i])
    if msgid == HEARTBEAT:
        status = _MF.MAV_STATE_ACTIVE if s.airborne[i] else _MF.MAV_STATE_STANDBY
        if srv.status[i] is not None:  # a failsafe's report (fakes.faults.Status)
            status = srv.status[i]
        return mav.heartbeat_encode(_MF.MAV_TYPE_FIXED_WING, _MF.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                    base_mode(s.mode[i], s.armed[i]), s.mode[i], status, 3)
    if msgid == SYS_STATUS:
        return mav.sys_status_encode(_SENSORS, _SENSORS, _SENSORS, 120, 12600, 150, 100,
                                     0, 0, 0, 0, 0, 0)
    if msgid == GPS_RAW_INT:
        gs = int(round(s.groundspeed[i] * 100))
        return mav.gps_raw_int_encode(int(round(uptime * 1e6)), 3, s.lat[i], s.lon[i], s.alt_mm[i],
                                      121, 200, gs, s.cog[i], 10)
    if msgid == LOCAL_POSITION_NED:
        return mav.local_position_ned_encode(ms, s.north[i], s.east[i], -s.up[i],
                                             s.vn[i], s.ve[i], -s.climb[i])
    if msgid == VFR_HUD:
        throttle = 45 if s.airborne[i] else 0
        return mav.vfr_hud_encode(s.airspeed[i], s.groundspeed[i], s.hdg[i] // 100, throttle,
                                  s.alt_msl[i], s.climb[i])
    if msgid == WIND:
        return mav.wind_encode(s.wind_dir[i], s.wind_speed[i], 0.0)
    if msgid == SYSTEM_TIME:
        return mav.system_time_encode(int((srv.unix_start + srv.t) * 1e6), ms)
    if msgid == NAMED_VALUE_FLOAT:
        if srv.field is None:
            return None
        return mav.named_value_float_encode(ms, b"FIELD", srv.field_value(i))
    if msgid == HOME_POSITION:
        lat, lon, alt = srv.home
        return mav.home_position_encode(int(round(lat * 1e7)), int(round(lon * 1e7)),
                                        int(round(alt * 1000)), 0.0, 0.0, 0.0, [1.0, 0, 0, 0],
                                        0.0, 0.0, 0.0, int(round(uptime * 1e6)))
    if msgid == AUTOPILOT_VERSION:
        return mav.autopilot_version_encode(CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0,
                                            [0] * 8, [0] * 8, [0] * 8, 0x1209, 0x5740 + i,
                                            0xFA4E0000 + i)
    if msgid == EXTENDED_SYS_STATE:
        landed = _MF.MAV_LANDED_STATE_IN_AIR if s.airborne[i] and not srv.landed[i] \
            else _MF.MAV_LANDED_STATE_ON_GROUND
        return mav.extended_sys_state_encode(_MF.MAV_VTOL_STATE_UNDEFINED, landed)
    return None


STREAMABLE = frozenset(DEFAULT_INTERVAL_S) | {NAMED_VALUE_FLOAT, HOME_POSITION,
                                             AUTOPILOT_VERSION, EXTENDED_SYS_STATE}

# REQUEST_DATA_STREAM groups (MAVProxy and older stations use them), as ArduPilot maps them.
DATA_STREAMS: dict[int, tuple[int, ...]] = {
    _MF.MAV_DATA_STREAM_EXTENDED_STATUS: (SYS_STATUS, GPS_RAW_INT),
    _MF.MAV_DATA_STREAM_POSITION: (GLOBAL_POSITION_INT, LOCAL_POSITION_NED),
    _MF.MAV_DATA_STREAM_EXTRA1: (ATTITUDE,),
    _MF.MAV_DATA_STREAM_EXTRA2: (VFR_HUD,),
    _MF.MAV_DATA_STREAM_EXTRA3: (SYSTEM_TIME, WIND),
}


def interval_us(seconds: float | None) -> int:
    """MESSAGE_INTERVAL value: microseconds, -1 when disabled."""
    return -1 if seconds is None else int(round(seconds * 1e6))


def quaternion_euler(q) -> tuple[float, float, float]:
    """(roll, pitch, yaw) radians of a unit quaternion (w, x, y, z), ZYX as ArduPilot's."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw
