"""What one fake vehicle does with each MAVLink message it receives, as ArduPlane does it.

Commands (COMMAND_LONG and COMMAND_INT alike) are answered with COMMAND_ACK: UNSUPPORTED for
commands ArduPlane would not know, DENIED for bad parameters, FAILED for the wrong mode.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fakes import aircraft as A
from fakes import params as P
from fakes import telemetry as T
from fakes.geodesy import geodetic_to_enu

M = mavlink
ACCEPTED, DENIED, FAILED, UNSUPPORTED = (M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_DENIED,
                                         M.MAV_RESULT_FAILED, M.MAV_RESULT_UNSUPPORTED)
FORCE_DISARM_MAGIC = 21196
_RELATIVE_FRAMES = (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                    M.MAV_FRAME_GLOBAL_TERRAIN_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)
_ABSOLUTE_FRAMES = (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT)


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


class Vehicle:
    """One aircraft's MAVLink endpoint: its encoder, peer, stream intervals and handlers.

    Attributes:
        i: index into the fleet arrays; sysid = i + 1.
        mav: pymavlink encoder (srcSystem = sysid, component 1).
        peer: (host, port) replies go to, or None before anyone has spoken.
        intervals: msgid -> seconds between sends, None when disabled.
        violations: SET_ATTITUDE_TARGET messages that would make ArduPlane take yaw from q.
    """

    def __init__(self, srv, i: int, peer=None):
        self.srv = srv
        self.i = i
        self.sysid = i + 1
        self.rejects = {r.command: r.count for r in srv.cfg.rejects if r.sysid == self.sysid}
        self.mav = M.MAVLink(None, srcSystem=self.sysid, srcComponent=1)
        self.peer = peer
        self.intervals: dict[int, float | None] = dict(T.DEFAULT_INTERVAL_S)
        if srv.field is not None:
            self.intervals[T.NAMED_VALUE_FLOAT] = T.FIELD_DEFAULT_INTERVAL_S
        self.violations = 0
        self.ignored_attitude = 0
        self._last_violation_text = -math.inf
        self._after_ack: list[int] = []

    # --- replies -------------------------------------------------------------------------
    def send(self, msg) -> None:
        self.srv.send(self, msg)

    def text(self, severity: int, text: str) -> None:
        """STATUSTEXT, as ArduPilot reports notable events."""
        self.send(self.mav.statustext_encode(severity, text[:50].encode()))

    def ack(self, command: int, result: int, msg) -> None:
        self.send(self.mav.command_ack_encode(command, result, 0, 0, msg.get_srcSystem(),
                                              msg.get_srcComponent()))

    def param_value(self, k: int) -> None:
        value = float(self.srv.fleet.params[self.i, k])
        self.send(self.mav.param_value_encode(P.NAMES[k].encode(), value, P.TYPES[k],
                                              P.COUNT, k))

    # --- dispatch ------------------------------------------------------------------------
    def handle(self, msg) -> None:
        """Act on one decoded message addressed to this vehicle."""
        handler = getattr(self, "on_" + msg.get_type(), None)
        if handler is not None:
            handler(msg)

    def on_COMMAND_LONG(self, msg) -> None:
        self._after_ack: list[int] = []
        if self.rejects.get(msg.command, 0) > 0:  # an injected fault (--reject)
            self.rejects[msg.command] -= 1
            self.text(M.MAV_SEVERITY_WARNING, f"Command {msg.command} refused (fault)")
            self.ack(msg.command, FAILED, msg)
            return
        try:
            result = self.command(Command(msg), msg)
        except (ValueError, OverflowError):  # NaN or absurd parameters, e.g. int(nan)
            result = DENIED
        self.ack(msg.command, result, msg)
        for msgid in self._after_ack:  # ArduPilot queues requested messages behind the ACK
            self.srv.send_now(self, msgid)

    on_COMMAND_INT = on_COMMAND_LONG

    def on_SET_MODE(self, msg) -> None:
        if msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self.set_mode(msg.custom_mode)

    def on_SET_ATTITUDE_TARGET(self, msg) -> None:
        fleet, i = self.srv.fleet, self.i
        if fleet.mode[i] != A.GUIDED:
            self.ignored_attitude += 1
            return
        t = self.srv.t
        if fleet.rate_profile:
            if not msg.type_mask & M.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE:
                fleet.rate_cmd[i] = msg.body_yaw_rate
                fleet.forced_until[i] = t + A.FORCED_TIMEOUT_S
            return
        # ArduPlane inverts the mask and keeps the attitude bit and the three rate bits.
        use = (msg.type_mask ^ 0xFF) & 0b10000111
        roll, _, _ = T.quaternion_euler(msg.q)
        if use & 0b10000001 or use == 0b10000000:
            fleet.forced_roll[i] = roll
            fleet.forced_until[i] = t + A.FORCED_TIMEOUT_S
        if use & 0b10000100 or use == 0b10000000:
            self.violations += 1
            if t - self._last_violation_text >= 1.0:
                self._last_violation_text = t
                self.text(M.MAV_SEVERITY_WARNING,
                          f"type_mask {msg.type_mask}: yaw from q ({self.violations})")
                self.send(self.mav.named_value_int_encode(int(t * 1000), b"ATT_VIOL",
                                                          self.violations))

    def on_SET_POSITION_TARGET_GLOBAL_INT(self, msg) -> None:
        if self.srv.fleet.mode[self.i] != A.GUIDED:
            return
        # ArduPlane's test: uses the altitude if any bit other than the z bit is set.
        if msg.type_mask & 0b1111111111111011:
            alt = self.altitude_above_home(msg.alt, msg.coordinate_frame)
            if alt is None:
                self.text(M.MAV_SEVERITY_WARNING,
                          "Invalid coord frame in SET_POSTION_TARGET_GLOBAL_INT")
            else:
                self.srv.fleet.alt_target[self.i] = alt

    def on_PARAM_REQUEST_LIST(self, msg) -> None:
        for k in range(P.COUNT):
            self.param_value(k)

    def on_PARAM_REQUEST_READ(self, msg) -> None:
        k = msg.param_index
        if k < 0:
            k = P.INDEX.get(_param_name(msg.param_id), -1)
        if 0 <= k < P.COUNT:
            self.param_value(k)

    def on_PARAM_SET(self, msg) -> None:
        k = P.INDEX.get(_param_name(msg.param_id))
        if k is None or not math.isfinite(msg.param_value):
            return
        self.srv.fleet.params[self.i, k] = P.coerce(k, msg.param_value)
        self.param_value(k)

    def on_MISSION_REQUEST_LIST(self, msg) -> None:
        # ArduPilot's mission always holds home as item 0, so an "empty" mission counts 1.
        count = 1 if msg.mission_type == M.MAV_MISSION_TYPE_MISSION else 0
        self.send(self.mav.mission_count_encode(msg.get_srcSystem(), msg.get_srcComponent(),
                                                count, msg.mission_type))

    def on_MISSION_REQUEST_INT(self, msg) -> None:
        if msg.seq != 0 or msg.mission_type != M.MAV_MISSION_TYPE_MISSION:
            self.send(self.mav.mission_ack_encode(msg.get_srcSystem(), msg.get_srcComponent(),
                                                  M.MAV_MISSION_INVALID_SEQUENCE,
                                                  msg.mission_type))
            return
        lat, lon, alt = self.srv.home
        self.send(self.mav.mission_item_int_encode(
            msg.get_srcSystem(), msg.get_srcComponent(), 0, M.MAV_FRAME_GLOBAL,
            M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, int(round(lat * 1e7)),
            int(round(lon * 1e7)), alt, msg.mission_type))

    on_MISSION_REQUEST = on_MISSION_REQUEST_INT

    def on_TIMESYNC(self, msg) -> None:
        if msg.tc1 == 0:
            self.send(self.mav.timesync_encode(max(int(self.srv.t * 1e9), 1), msg.ts1))

    def on_REQUEST_DATA_STREAM(self, msg) -> None:
        ids = (T.DATA_STREAMS.get(msg.req_stream_id, ()) if msg.req_stream_id else
               tuple(m for group in T.DATA_STREAMS.values() for m in group))
        seconds = 1.0 / msg.req_message_rate if msg.start_stop and msg.req_message_rate else None
        for msgid in ids:
            self.srv.set_interval(self, msgid, seconds)

    # --- commands ------------------------------------------------------------------------
    def command(self, c: Command, msg) -> int:
        """Carry out one command; returns the MAV_RESULT."""
        fleet, i = self.srv.fleet, self.i
        guided = fleet.mode[i] == A.GUIDED
        cmd = c.command
        if cmd == M.MAV_CMD_DO_SET_MODE:
            if not int(c.p1) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return UNSUPPORTED
            return ACCEPTED if self.set_mode(int(c.p2)) else FAILED
        if cmd == M.MAV_CMD_COMPONENT_ARM_DISARM:
            return self.arm(c)
        if cmd == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            msgid, us = int(c.p1), c.p2
            if msgid not in T.STREAMABLE:
                return DENIED
            seconds = None if us < 0 else T.DEFAULT_INTERVAL_S.get(msgid) if us == 0 else us / 1e6
            if msgid == T.NAMED_VALUE_FLOAT and us == 0:
                seconds = T.FIELD_DEFAULT_INTERVAL_S
            self.srv.set_interval(self, msgid, seconds)
            return ACCEPTED
        if cmd == M.MAV_CMD_GET_MESSAGE_INTERVAL:
            msgid = int(c.p1)
            if msgid not in T.STREAMABLE:
                return DENIED
            self.send(self.mav.message_interval_encode(
                msgid, T.interval_us(self.intervals.get(msgid))))
            return ACCEPTED
        if cmd == M.MAV_CMD_REQUEST_MESSAGE:
            msgid = int(c.p1)
            if not self.srv.can_send(msgid):
                return FAILED
            self._after_ack.append(msgid)
            return ACCEPTED
        if cmd == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._after_ack.append(T.AUTOPILOT_VERSION)
            return ACCEPTED
        if cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.set_mode(A.RTL)
            return ACCEPTED
        if cmd == M.MAV_CMD_NAV_LOITER_UNLIM:
            self.set_mode(A.LOITER)
            return ACCEPTED
        if cmd == M.MAV_CMD_MISSION_START:
            if c.p1 or c.p2:
                return DENIED
            self.set_mode(A.AUTO)
            return ACCEPTED
        if cmd == M.MAV_CMD_NAV_TAKEOFF:
            return FAILED  # a plain (non-VTOL) plane takes off in TAKEOFF mode only
        if cmd == M.MAV_CMD_DO_REPOSITION:
            return self.reposition(c)
        if cmd == M.MAV_CMD_DO_CHANGE_SPEED:
            if fleet.mode[i] not in (A.GUIDED, A.AUTO) or int(c.p1) != M.SPEED_TYPE_AIRSPEED:
                return FAILED
            if c.p2 > 0:
                fleet.speed_override[i] = c.p2
            return ACCEPTED
        if cmd == M.MAV_CMD_GUIDED_CHANGE_SPEED:
            if not guided:
                return FAILED
            if int(c.p1) != M.SPEED_TYPE_AIRSPEED:
                return DENIED
            if not fleet.param("AIRSPEED_MIN")[i] <= c.p2 <= fleet.param("AIRSPEED_MAX")[i]:
                return FAILED
            fleet.speed_override[i] = c.p2
            return ACCEPTED
        if cmd == M.MAV_CMD_DO_CHANGE_ALTITUDE:  # param1 altitude, param2 its MAV_FRAME
            alt = self.altitude_above_home(c.p1, int(c.p2))
            if alt is None:
                return DENIED
            fleet.alt_target[i] = alt
            fleet.alt_rate[i] = np.inf
            return ACCEPTED
        if cmd in _GUIDED_SLEW and not self.srv.cfg.guided_slew:
            return UNSUPPORTED  # a build without AP_PLANE_OFFBOARD_GUIDED_SLEW_ENABLED
        if cmd == M.MAV_CMD_GUIDED_CHANGE_ALTITUDE:
            if not guided:
                return FAILED
            if c.z in (-1.0, 0.0):
                return DENIED
            alt = self.altitude_above_home(c.z, c.frame)
            if alt is None:
                return DENIED
            fleet.alt_target[i] = alt
            fleet.alt_rate[i] = abs(c.p3) if c.p3 else np.inf
            return ACCEPTED
        if cmd == M.MAV_CMD_GUIDED_CHANGE_HEADING:
            if not guided:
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
        return UNSUPPORTED

    def set_mode(self, mode: int) -> bool:
        fleet, i = self.srv.fleet, self.i
        old = int(fleet.mode[i])
        if not fleet.set_mode(i, mode):
            return False
        if mode != old:
            self.text(M.MAV_SEVERITY_INFO, f"Mode {A.MODE_NAMES[mode]}")
        return True

    def arm(self, c: Command) -> int:
        fleet, i = self.srv.fleet, self.i
        if c.p1 == 1.0:
            if not fleet.armed[i]:
                fleet.set_armed(i, True)
                self.text(M.MAV_SEVERITY_INFO, "Arming motors")
            return ACCEPTED
        if c.p1 == 0.0:
            if fleet.airborne[i] and int(c.p2) != FORCE_DISARM_MAGIC:
                self.text(M.MAV_SEVERITY_WARNING, "Disarm refused: flying")
                return FAILED
            fleet.set_armed(i, False)
            fleet.airborne[i] = False
            self.text(M.MAV_SEVERITY_INFO, "Disarming motors")
            return ACCEPTED
        return UNSUPPORTED

    def reposition(self, c: Command) -> int:
        fleet, i = self.srv.fleet, self.i
        if (c.x == 0 and c.y == 0) or not (-90 <= c.x <= 90 and -180 <= c.y <= 180):
            return DENIED
        if not (int(c.p2) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE or fleet.mode[i] == A.GUIDED):
            return FAILED
        alt = None if math.isnan(c.z) else self.altitude_above_home(c.z, c.frame)
        self.set_mode(A.GUIDED)
        east, north, _ = geodetic_to_enu(c.x, c.y, 0.0, self.srv.home)
        radius = c.p3 if not math.isnan(c.p3) and c.p3 > 0 else 0.0
        ccw = not (math.isnan(c.p4) or c.p4 == 0)
        fleet.guided_point(i, float(east), float(north), alt, radius, ccw)
        return ACCEPTED

    def altitude_above_home(self, z: float, frame: int) -> float | None:
        """Metres above home of an altitude z in a MAV_FRAME, None for frames ArduPlane rejects."""
        if frame in _RELATIVE_FRAMES:
            return float(z)
        if frame in _ABSOLUTE_FRAMES:
            return float(z) - self.srv.home[2]
        return None


_GUIDED_SLEW = (M.MAV_CMD_GUIDED_CHANGE_SPEED, M.MAV_CMD_GUIDED_CHANGE_ALTITUDE,
                M.MAV_CMD_GUIDED_CHANGE_HEADING)


def _param_name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode(errors="replace")
    return raw.split("\x00", 1)[0]
