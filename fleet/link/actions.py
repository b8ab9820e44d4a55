"""Acknowledged vehicle commands as a capability over a link: modes, arming, altitude, streams.

`Action(link)` is to a Link what MAVSDK's Action plugin is to a system: a small object that
speaks through the link's public `send_command` and `wait`. Each method sends one acknowledged
command; with ``wait=True`` (the default) it polls until the ACK and raises CommandRejected on
DENIED, FAILED, UNSUPPORTED or no ACK, otherwise it returns the pending handle for Link.wait().
"""

from __future__ import annotations

from collections.abc import Iterable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.errors import CommandRejected, LinkError
from fleet.link.commands import CommandHandle, ParamHandle
from fleet.link.protocol import PlaneMode


class Action:
    """Modes, arming, altitude layers and message streams of the vehicles on `link`."""

    def __init__(self, link) -> None:
        self.link = link

    def _maybe_wait(self, handle: CommandHandle, wait: bool) -> CommandHandle:
        return self.link.wait([handle])[0] if wait else handle

    def set_mode(self, sysid: int, mode: PlaneMode | str, wait: bool = True) -> CommandHandle:
        """Switch to a Plane mode (a PlaneMode, or its name: "GUIDED", "TAKEOFF", ...) with
        MAV_CMD_DO_SET_MODE."""
        if isinstance(mode, str):
            if mode.upper() not in PlaneMode.__members__:
                raise CommandRejected(f"vehicle {sysid}: unknown Plane mode {mode!r}")
            mode = PlaneMode[mode.upper()]
        number = int(mode)
        h = self.link.send_command(
            sysid, mavlink.MAV_CMD_DO_SET_MODE, (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number)
        )
        return self._maybe_wait(h, wait)

    def arm(self, sysid: int, wait: bool = True, force: bool = False) -> CommandHandle:
        """Arm (MAV_CMD_COMPONENT_ARM_DISARM); `force` bypasses pre-arm checks (21196)."""
        h = self.link.send_command(
            sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1, 21196 if force else 0)
        )
        return self._maybe_wait(h, wait)

    def disarm(self, sysid: int, wait: bool = True, force: bool = False) -> CommandHandle:
        """Disarm (MAV_CMD_COMPONENT_ARM_DISARM); `force` disarms in flight (21196)."""
        h = self.link.send_command(
            sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0, 21196 if force else 0)
        )
        return self._maybe_wait(h, wait)

    def change_altitude(
        self, sysid: int, altitude: float, climb_rate: float = 0.0, wait: bool = True
    ) -> CommandHandle:
        """Hold `altitude` metres above home in GUIDED (MAV_CMD_GUIDED_CHANGE_ALTITUDE).

        Sent as COMMAND_INT in MAV_FRAME_GLOBAL_RELATIVE_ALT with z = altitude, because that
        is where ArduPlane reads it; param3 = climb_rate m/s (0 = as fast as it can).
        ArduPlane answers FAILED outside GUIDED and DENIED for altitude 0 or -1. A build without
        the guided-slew commands answers UNSUPPORTED: the handle then goes on as
        MAV_CMD_DO_CHANGE_ALTITUDE (COMMAND_INT, param1 altitude, param2 its frame), which
        ArduPlane always handles.
        """
        relative = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
        h = self.link.send_command(
            sysid, mavlink.MAV_CMD_GUIDED_CHANGE_ALTITUDE,
            (0, 0, abs(climb_rate), 0, 0, 0, altitude), frame=relative,
            fallback=(mavlink.MAV_CMD_DO_CHANGE_ALTITUDE, (altitude, relative), relative),
        )
        return self._maybe_wait(h, wait)

    def set_param(self, sysid: int, name: str, value: float, wait: bool = True,
                  param_type: str | int = "INT8") -> CommandHandle:
        """Set parameter `name` (PARAM_SET; `param_type` a MAV_PARAM_TYPE or its name: "INT8",
        "INT16", "REAL32", ...), done when the vehicle's PARAM_VALUE reads `value` (sent again,
        like a command, while none comes)."""
        if isinstance(param_type, str):
            param_type = getattr(mavlink, f"MAV_PARAM_TYPE_{param_type.upper()}")
        h = self.link.commands.submit(ParamHandle(
            sysid, ParamHandle.key(name), (), param=name, value=float(value),
            param_type=param_type))
        return self._maybe_wait(h, wait)

    def read_param(self, sysid: int, name: str, wait: bool = True) -> CommandHandle:
        """Read parameter `name` (PARAM_REQUEST_READ): the handle's `value` and `param_type`
        once done; it fails after its tries if the vehicle has no such parameter."""
        h = self.link.commands.submit(ParamHandle(sysid, ParamHandle.key(name), (), param=name,
                                                  read=True))
        return self._maybe_wait(h, wait)

    def request_message(self, sysid: int, msgid: int, wait: bool = True) -> CommandHandle:
        """Ask for one message now (MAV_CMD_REQUEST_MESSAGE); it arrives through poll()."""
        h = self.link.send_command(sysid, mavlink.MAV_CMD_REQUEST_MESSAGE, (msgid,),
                                   report=False)
        return self._maybe_wait(h, wait)

    def request_streams(
        self, rates_hz: dict[str, float], ids: Iterable[int] | None = None
    ) -> list[CommandHandle]:
        """Ask each vehicle (default: all alive) to stream messages at rates_hz {name: Hz}
        with MAV_CMD_SET_MESSAGE_INTERVAL (param2 = interval µs; 0 Hz stops a stream).
        Returns the handles without waiting; pass them to Link.wait() to block."""
        chosen = self.link.ids() if ids is None else list(ids)
        handles = []
        for name, hz in rates_hz.items():
            msgid = getattr(mavlink, f"MAVLINK_MSG_ID_{name.upper()}", None)
            if msgid is None:
                raise LinkError(f"unknown MAVLink message {name!r} in the stream rates")
            interval = -1.0 if hz <= 0 else 1e6 / hz
            for sysid in chosen:
                handles.append(self.link.send_command(
                    sysid, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (msgid, interval), report=False))
        return handles
