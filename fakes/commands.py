"""What a fake vehicle does with each command it is sent, as ArduPlane does it.

COMMAND_LONG and COMMAND_INT alike (`Command`) go to one small handler per MAV_CMD, which
returns the MAV_RESULT of the COMMAND_ACK: UNSUPPORTED for commands ArduPlane would not know,
DENIED for bad parameters, FAILED for the wrong mode. A build without the guided-slew commands
(`--no-guided-slew`) answers UNSUPPORTED to all three of them.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fakes import aircraft as A
from fakes import telemetry as T
from fakes.geodesy import geodetic_to_enu

M = mavlink
ACCEPTED, DENIED, FAILED, UNSUPPORTED = (M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_DENIED,
                                         M.MAV_RESULT_FAILED, M.MAV_RESULT_UNSUPPORTED)
FORCE_DISARM_MAGIC = 21196
_RELATIVE_FRAMES = (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                    M.MAV_FRAME_GLOBAL_TERRAIN_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)
_ABSOLUTE_FRAMES = (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT)
_GUIDED_SLEW = (M.MAV_CMD_GUIDED_CHANGE_SPEED, M.MAV_CMD_GUIDED_CHANGE_ALTITUDE,
                M.MAV_CMD_GUIDED_CHANGE_HEADING)


class Command:
    """A COMMAND_LONG or COMMAND_INT in one shape: params 1-4, x/y degrees, z metres, frame."""

    def __init__(self, msg):
        self.command = msg.command
        self.p1, self.p2, self.p3, self.p4 = msg.param1, msg.param2, msg.param3, msg.param4
        if msg.get_msgId() == M.MAVLINK_MSG_ID_COMMAND_INT:
            self.x, self.y, self.z, self.frame = msg.x * 1e-7, msg.y * 1e-7, msg.z, msg.frame
        else:  # ArduPilot converts COMMAND_LONG with a relative-altitude frame.
            self.x, self.y, self.z = msg.param5, msg.param6, msg.param7
            self.frame = M.MAV_FRAME_GLOBAL_RELATIVE_ALT


def altitude_above_home(home, z: float, frame: int) -> float | None:
    """Metres above home of an altitude z in a MAV_FRAME (home (lat, lon, alt m MSL)), None for
    frames ArduPlane rejects."""
    if frame in _RELATIVE_FRAMES:
        return float(z)
    if frame in _ABSOLUTE_FRAMES:
        return float(z) - home[2]
    return None


def execute(v, c: Command) -> int:
    """Carry out command `c` on the fake vehicle `v` (a fakes.protocol.Vehicle); the MAV_RESULT."""
    if c.command in _GUIDED_SLEW and not v.srv.cfg.guided_slew:
        return UNSUPPORTED  # a build without AP_PLANE_OFFBOARD_GUIDED_SLEW_ENABLED
    handler = _HANDLERS.get(c.command)
    return UNSUPPORTED if handler is None else handler(v, c)


def _set_mode(v, c: Command) -> int:
    if not int(c.p1) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return UNSUPPORTED
    return ACCEPTED if v.set_mode(int(c.p2)) else FAILED


def _arm_disarm(v, c: Command) -> int:
    fleet, i = v.srv.fleet, v.i
    if c.p1 == 1.0:
        if not fleet.armed[i]:
            fleet.set_armed(i, True)
            v.text(M.MAV_SEVERITY_INFO, "Arming motors")
        return ACCEPTED
    if c.p1 == 0.0:
        if fleet.airborne[i] and int(c.p2) != FORCE_DISARM_MAGIC:
            v.text(M.MAV_SEVERITY_WARNING, "Disarm refused: flying")
            return FAILED
        fleet.set_armed(i, False)
        fleet.airborne[i] = False
        v.text(M.MAV_SEVERITY_INFO, "Disarming motors")
        return ACCEPTED
    return UNSUPPORTED


def _set_message_interval(v, c: Command) -> int:
    msgid, us = int(c.p1), c.p2
    if msgid not in T.STREAMABLE:
        return DENIED
    seconds = None if us < 0 else T.DEFAULT_INTERVAL_S.get(msgid) if us == 0 else us / 1e6
    if msgid == T.NAMED_VALUE_FLOAT and us == 0:
        seconds = T.FIELD_DEFAULT_INTERVAL_S
    v.srv.set_interval(v, msgid, seconds)
    return ACCEPTED


def _get_message_interval(v, c: Command) -> int:
    msgid = int(c.p1)
    if msgid not in T.STREAMABLE:
        return DENIED
    v.send(v.mav.message_interval_encode(msgid, T.interval_us(v.intervals.get(msgid))))
    return ACCEPTED


def _request_message(v, c: Command) -> int:
    msgid = int(c.p1)
    if not v.srv.can_send(msgid):
        return FAILED
    v.after_ack.append(msgid)
    return ACCEPTED


def _request_capabilities(v, c: Command) -> int:
    v.after_ack.append(T.AUTOPILOT_VERSION)
    return ACCEPTED


def _mode_command(mode: int):
    def handler(v, c: Command) -> int:
        v.set_mode(mode)
        return ACCEPTED
    return handler


def _mission_start(v, c: Command) -> int:
    if c.p1 or c.p2:
        return DENIED
    v.set_mode(A.AUTO)
    return ACCEPTED


def _takeoff(v, c: Command) -> int:
    return FAILED  # a plain (non-VTOL) plane takes off in TAKEOFF mode only


def _reposition(v, c: Command) -> int:
    fleet, i = v.srv.fleet, v.i
    if (c.x == 0 and c.y == 0) or not (-90 <= c.x <= 90 and -180 <= c.y <= 180):
        return DENIED
    if not (int(c.p2) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE or fleet.mode[i] == A.GUIDED):
        return FAILED
    alt = None if math.isnan(c.z) else altitude_above_home(v.srv.home, c.z, c.frame)
    v.set_mode(A.GUIDED)
    east, north, _ = geodetic_to_enu(c.x, c.y, 0.0, v.srv.home)
    radius = c.p3 if not math.isnan(c.p3) and c.p3 > 0 else 0.0
    ccw = not (math.isnan(c.p4) or c.p4 == 0)
    fleet.guided_point(i, float(east), float(north), alt, radius, ccw)
    return ACCEPTED


def _change_speed(v, c: Command) -> int:
    fleet, i = v.srv.fleet, v.i
    if fleet.mode[i] not in (A.GUIDED, A.AUTO) or int(c.p1) != M.SPEED_TYPE_AIRSPEED:
        return FAILED
    if c.p2 > 0:
        fleet.speed_override[i] = c.p2
    return ACCEPTED


def _guided_change_speed(v, c: Command) -> int:
    fleet, i = v.srv.fleet, v.i
    if fleet.mode[i] != A.GUIDED:
        return FAILED
    if int(c.p1) != M.SPEED_TYPE_AIRSPEED:
        return DENIED
    if not fleet.param("AIRSPEED_MIN")[i] <= c.p2 <= fleet.param("AIRSPEED_MAX")[i]:
        return FAILED
    fleet.speed_override[i] = c.p2
    return ACCEPTED


def _change_altitude(v, c: Command) -> int:  # param1 altitude, param2 its MAV_FRAME
    alt = altitude_above_home(v.srv.home, c.p1, int(c.p2))
    if alt is None:
        return DENIED
    v.srv.fleet.alt_target[v.i] = alt
    v.srv.fleet.alt_rate[v.i] = np.inf
    return ACCEPTED


def _guided_change_altitude(v, c: Command) -> int:
    fleet, i = v.srv.fleet, v.i
    if fleet.mode[i] != A.GUIDED:
        return FAILED
    if c.z in (-1.0, 0.0):
        return DENIED
    alt = altitude_above_home(v.srv.home, c.z, c.frame)
    if alt is None:
        return DENIED
    fleet.alt_target[i] = alt
    fleet.alt_rate[i] = abs(c.p3) if c.p3 else np.inf
    return ACCEPTED


def _guided_change_heading(v, c: Command) -> int:
    fleet, i = v.srv.fleet, v.i
    if fleet.mode[i] != A.GUIDED:
        return FAILED
    if not 0.0 <= c.p2 < 360.0:
        return DENIED
    kind = int(c.p1)
    if kind == M.HEADING_TYPE_DEFAULT:
        fleet.heading_target[i] = np.nan
        return ACCEPTED
    if kind not in (M.HEADING_TYPE_COURSE_OVER_GROUND, M.HEADING_TYPE_HEADING):
        return DENIED
    fleet.heading_target[i] = math.radians(c.p2)
    fleet.heading_cog[i] = kind == M.HEADING_TYPE_COURSE_OVER_GROUND
    fleet.heading_bank[i] = math.atan(max(c.p3, 0.05) / A.G)
    return ACCEPTED


_HANDLERS = {
    M.MAV_CMD_DO_SET_MODE: _set_mode,
    M.MAV_CMD_COMPONENT_ARM_DISARM: _arm_disarm,
    M.MAV_CMD_SET_MESSAGE_INTERVAL: _set_message_interval,
    M.MAV_CMD_GET_MESSAGE_INTERVAL: _get_message_interval,
    M.MAV_CMD_REQUEST_MESSAGE: _request_message,
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _request_capabilities,
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: _mode_command(A.RTL),
    M.MAV_CMD_NAV_LOITER_UNLIM: _mode_command(A.LOITER),
    M.MAV_CMD_MISSION_START: _mission_start,
    M.MAV_CMD_NAV_TAKEOFF: _takeoff,
    M.MAV_CMD_DO_REPOSITION: _reposition,
    M.MAV_CMD_DO_CHANGE_SPEED: _change_speed,
    M.MAV_CMD_GUIDED_CHANGE_SPEED: _guided_change_speed,
    M.MAV_CMD_DO_CHANGE_ALTITUDE: _change_altitude,
    M.MAV_CMD_GUIDED_CHANGE_ALTITUDE: _guided_change_altitude,
    M.MAV_CMD_GUIDED_CHANGE_HEADING: _guided_change_heading,
}
