"""What one fake vehicle does with each MAVLink message it receives, as ArduPlane does it.

Commands (COMMAND_LONG and COMMAND_INT alike) are carried out by `fakes.commands` and answered
with COMMAND_ACK.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fakes import aircraft as A
from fakes import params as P
from fakes import telemetry as T
from fakes.commands import DENIED, FAILED, Command, altitude_above_home, execute
from fakes.signing import REFUSED_WHILE_ARMED, UNSIGNED_ACCEPTED, AutopilotSigning

M = mavlink


class Vehicle:
    """One aircraft's MAVLink endpoint: its encoder, peer, stream intervals and handlers.

    Attributes:
        i: index into the fleet arrays; sysid = i + 1.
        mav: pymavlink encoder (srcSystem = sysid, component 1).
        peer: (host, port) replies go to, or None before anyone has spoken.
        intervals: msgid -> seconds between sends, None when disabled.
        violations: SET_ATTITUDE_TARGET messages that would make ArduPlane take yaw from q.
        signing: its MAVLink 2 key and what signing refused (fakes.signing).
        enforced: packets ignored for coming from another system id under SYSID_ENFORCE.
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
        self.after_ack: list[int] = []
        self.params = P.visible(srv.cfg.param_names)  # the parameters of its generation
        self._param_index = {k: n for n, k in enumerate(self.params)}
        self.signing = AutopilotSigning()
        self.enforced = 0
        if srv.cfg.signing_key is not None:
            self.signing.install(self.mav, srv.cfg.signing_key, 0)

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
                                              len(self.params), self._param_index[k]))

    # --- dispatch ------------------------------------------------------------------------
    def accepts(self, msg) -> bool:
        """Whether ArduPilot would carry out `msg`: signed with the key, if there is one
        (GCS_Signing), and, under SYSID_ENFORCE, from this vehicle's own system id or
        SYSID_MYGCS (GCS_MAVLINK::accept_packet); RADIO and RADIO_STATUS pass both."""
        if not self.signing.accepts(msg):
            return False
        gcs, enforced = P.gcs_lock(self.srv.fleet.params[self.i], self.srv.cfg.param_names)
        if (enforced and msg.get_msgId() not in UNSIGNED_ACCEPTED
                and msg.get_srcSystem() not in (self.sysid, gcs)):
            self.enforced += 1
            return False
        return True

    def handle(self, msg) -> None:
        """Act on one decoded message addressed to this vehicle."""
        handler = getattr(self, "on_" + msg.get_type(), None)
        if handler is not None:
            handler(msg)

    def on_COMMAND_LONG(self, msg) -> None:
        self.after_ack = []
        if self.rejects.get(msg.command, 0) > 0:  # an injected fault (--reject)
            self.rejects[msg.command] -= 1
            self.text(M.MAV_SEVERITY_WARNING, f"Command {msg.command} refused (fault)")
            self.ack(msg.command, FAILED, msg)
            return
        try:
            result = execute(self, Command(msg))
        except (ValueError, OverflowError):  # NaN or absurd parameters, e.g. int(nan)
            result = DENIED
        self.ack(msg.command, result, msg)
        for msgid in self.after_ack:  # ArduPilot queues requested messages behind the ACK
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
            alt = altitude_above_home(self.srv.home, msg.alt, msg.coordinate_frame)
            if alt is None:
                self.text(M.MAV_SEVERITY_WARNING,
                          "Invalid coord frame in SET_POSTION_TARGET_GLOBAL_INT")
            else:
                self.srv.fleet.alt_target[self.i] = alt

    def on_PARAM_REQUEST_LIST(self, msg) -> None:
        for k in self.params:
            self.param_value(k)

    def on_PARAM_REQUEST_READ(self, msg) -> None:
        n = msg.param_index
        if n < 0:
            k = P.INDEX.get(_param_name(msg.param_id), -1)
        else:
            k = self.params[n] if n < len(self.params) else -1
        if k in self._param_index:
            self.param_value(k)

    def on_PARAM_SET(self, msg) -> None:
        k = P.INDEX.get(_param_name(msg.param_id))
        if k not in self._param_index or not math.isfinite(msg.param_value):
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

    def on_SETUP_SIGNING(self, msg) -> None:
        # Carried out only if it passed `accepts`: once a key is set, it must come signed.
        # ArduPilot refuses it while armed (GCS_MAVLINK::handle_setup_signing) and says so.
        if self.srv.fleet.armed[self.i]:
            self.text(M.MAV_SEVERITY_WARNING, REFUSED_WHILE_ARMED)
            return
        self.signing.install(self.mav, bytes(msg.secret_key), int(msg.initial_timestamp))

    def on_TIMESYNC(self, msg) -> None:
        if msg.tc1 == 0:
            self.send(self.mav.timesync_encode(max(int(self.srv.uptime(self.i) * 1e9), 1),
                                               msg.ts1))

    def on_REQUEST_DATA_STREAM(self, msg) -> None:
        ids = (T.DATA_STREAMS.get(msg.req_stream_id, ()) if msg.req_stream_id else
               tuple(m for group in T.DATA_STREAMS.values() for m in group))
        seconds = 1.0 / msg.req_message_rate if msg.start_stop and msg.req_message_rate else None
        for msgid in ids:
            self.srv.set_interval(self, msgid, seconds)

    def set_mode(self, mode: int) -> bool:
        fleet, i = self.srv.fleet, self.i
        old = int(fleet.mode[i])
        if not fleet.set_mode(i, mode):
            return False
        if mode != old:
            self.text(M.MAV_SEVERITY_INFO, f"Mode {A.MODE_NAMES[mode]}")
        return True

def _param_name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode(errors="replace")
    return raw.split("\x00", 1)[0]
