"""The protocol rules the station and replay share: who speaks, when a vehicle is lost, what its
heartbeat means.

`Roster` holds what is known of each vehicle heard (`fleet.link.state.VehicleState`) and applies
the heartbeat state machine to it: a vehicle joins with its first heartbeat (if the admission
policy of `fleet.link.admit` lets it; a refused one is counted and named once), its mode and arming
follow its heartbeats. Liveness comes from all its traffic, not from heartbeats alone: it is
lost after LOST_AFTER seconds of vehicle time without any packet (its positions stream at
20 Hz or more, so a 3 s silence is unambiguous on a lossy radio where three heartbeats in a row
may be lost), and back with the next. A restart of its time_boot_ms is a reboot. Only the
component of its first heartbeat speaks for a vehicle, and ground stations (MAV_TYPE_GCS) and
heartbeats without an autopilot are not vehicles. The live link feeds it packets as they
arrive; replay feeds it the packets of a tlog, and both get the same events.
"""

from __future__ import annotations

import enum
import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.link.admit import AdmitPolicy
from fleet.link.state import VehicleState
from fleet.records import Event, EventKind

GCS_SYSID = 255
GCS_COMPID = 190
HEARTBEAT_PERIOD = 1.0  # s of vehicle time between the station's heartbeats
# MAV_STATEs of an aircraft in trouble (ArduPilot reports CRITICAL in a failsafe): out of the swarm
FAILSAFE = frozenset({mavlink.MAV_STATE_CRITICAL, mavlink.MAV_STATE_EMERGENCY,
                      mavlink.MAV_STATE_POWEROFF, mavlink.MAV_STATE_FLIGHT_TERMINATION})
ON_GROUND = mavlink.MAV_LANDED_STATE_ON_GROUND  # EXTENDED_SYS_STATE: the aircraft has landed
LOST_AFTER = 3.0  # s of vehicle time without a heartbeat
# Heartbeat, loss and time-out checks run every HOUSEKEEPING of vehicle time, so a loss is
# detected within 0.05 s of its 3 s whatever the speed-up.
HOUSEKEEPING = 0.05
STALE_AFTER = 1.0  # s of vehicle time: an older position or reading is not used
SEVERITY_LEVEL = {0: "error", 1: "error", 2: "error", 3: "error", 4: "warn"}  # STATUSTEXT



class PlaneMode(enum.IntEnum):
    """ArduPlane's flight modes: HEARTBEAT custom_mode numbers."""

    MANUAL = 0
    CIRCLE = 1
    STABILIZE = 2
    TRAINING = 3
    ACRO = 4
    FBWA = 5
    FBWB = 6
    CRUISE = 7
    AUTOTUNE = 8
    AUTO = 10
    RTL = 11
    LOITER = 12
    TAKEOFF = 13
    AVOID_ADSB = 14
    GUIDED = 15
    INITIALISING = 16


MAV_MODE_FLAG_SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_NAMES = {m.value: m.name for m in PlaneMode}


def mode_name(custom_mode: int) -> str:
    """Plane mode name for a custom_mode number ("MODE<n>" when unknown)."""
    return _NAMES.get(custom_mode, f"MODE{custom_mode}")


def is_vehicle(kind: int, autopilot: int) -> bool:
    """Whether a HEARTBEAT of MAV_TYPE `kind` and MAV_AUTOPILOT `autopilot` is a vehicle's (not a
    ground station's, nor a component without an autopilot)."""
    return kind != mavlink.MAV_TYPE_GCS and autopilot != mavlink.MAV_AUTOPILOT_INVALID


def gcs_heartbeat() -> mavlink.MAVLink_heartbeat_message:
    """The station's own HEARTBEAT: a ground station, no autopilot, active."""
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3)


def statustext_event(t: float, sysid: int, severity: int, text: str | bytes) -> Event:
    """The event of a vehicle's STATUSTEXT at mission time `t` (s): severities 0-3 are errors,
    4 warnings, the rest information."""
    if isinstance(text, bytes):
        text = text.decode(errors="replace")
    return Event(t, EventKind.STATUSTEXT, SEVERITY_LEVEL.get(severity, "info"),
                 f"vehicle {sysid}: {text}", sysid)


class Roster:
    """The vehicles heard, by system id, and the heartbeat state machine over them.

    Args:
        policy: which aircraft may join (fleet.link.admit); default any aircraft.

    Attributes:
        states: system id -> its VehicleState (every vehicle admitted).
        strays: system id -> packets dropped because that aircraft was refused or never
            sent a heartbeat (ground stations and components without an autopilot are no
            strays: they are not vehicles).
    """

    def __init__(self, policy: AdmitPolicy | None = None) -> None:
        self.states: dict[int, VehicleState] = {}
        self.policy = policy if policy is not None else AdmitPolicy()
        self.strays: dict[int, int] = {}
        self._where: dict[str | None, int] = {}  # endpoint -> aircraft admitted on it
        self._refused: set[int] = set()
        # No vehicle can be lost from _scanned to _quiet_until (mission time): the oldest
        # `seen` of the last scan plus LOST_AFTER, since `seen` only grows (and a vehicle heard
        # since, new or back, was heard after it).
        self._scanned, self._quiet_until = math.inf, -math.inf

    def stray(self, sysid: int) -> None:
        """A packet from `sysid`, which is not an admitted vehicle, was dropped."""
        self.strays[sysid] = self.strays.get(sysid, 0) + 1

    def speaker(self, sysid: int, compid: int) -> VehicleState | None:
        """The state of vehicle `sysid` if `compid` is the component that speaks for it."""
        s = self.states.get(sysid)
        return s if s is not None and s.component == compid else None

    def heartbeat(self, t: float, sysid: int, compid: int, base_mode: int, custom_mode: int,
                  where: str | None = None, system_status: int = -1,
                  kind: int = mavlink.MAV_TYPE_FIXED_WING,
                  ) -> tuple[VehicleState | None, list[Event]]:
        """Apply a vehicle's HEARTBEAT (MAV_TYPE `kind`) seen at mission time `t` (s); `where`
        names the endpoint it came from. Returns its state (None when another component sent
        it, or the policy refuses it) and the events: joined or refused, back, mode, arming and
        failsafe changes."""
        s = self.states.get(sysid)
        mode = mode_name(custom_mode)
        armed = bool(base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
        events: list[Event] = []
        if s is None:
            why = self.policy.refusal(sysid, kind, where, self._where.get(where, 0))
            if why is not None:
                return None, self._refuse(t, sysid, why, where)
            self._where[where] = self._where.get(where, 0) + 1
            s = self.states[sysid] = VehicleState(sysid, component=compid)
            on = f" on {where}" if where else ""
            events.append(Event(t, EventKind.JOINED, "info", f"vehicle {sysid} joined ({mode}, "
                                f"{'armed' if armed else 'disarmed'}){on}", sysid))
        elif compid != s.component:
            return None, events
        elif not s.alive:
            events.append(Event(t, EventKind.BACK, "info", f"vehicle {sysid} back ({mode})", sysid))
        else:
            if mode != s.mode:
                events.append(Event(t, EventKind.MODE, "info",
                                    f"vehicle {sysid} mode {s.mode} -> {mode}", sysid))
            if armed != s.armed:
                events.append(Event(t, EventKind.ARMING, "info",
                                    f"vehicle {sysid} {'armed' if armed else 'disarmed'}", sysid))
            if (system_status in FAILSAFE) != (s.system_status in FAILSAFE):
                events.append(status_event(t, sysid, system_status))
        s.system_status = system_status
        s.packets += 1
        s.seen_heartbeat = s.seen = t
        s.alive = True
        s.mode, s.custom_mode, s.armed = mode, custom_mode, armed
        return s, events

    def not_vehicle(self, t: float, sysid: int, kind: int, where: str | None) -> list[Event]:
        """A heartbeat of MAV_TYPE `kind` without an autopilot, or a ground station's: another
        ground station (not a component of an admitted vehicle) is counted and named once."""
        if sysid in self.states or kind != mavlink.MAV_TYPE_GCS:
            return []  # a companion computer, a camera ... of a vehicle: not ours to judge
        return self._refuse(t, sysid, "another ground station", where, who="system")

    def _refuse(self, t: float, sysid: int, why: str, where: str | None,
                who: str = "vehicle") -> list[Event]:
        """Count a refused aircraft's heartbeat; the event, the first time only."""
        self.stray(sysid)
        if sysid in self._refused:
            return []
        self._refused.add(sysid)
        on = f" on {where}" if where else ""
        return [Event(t, EventKind.REFUSED, "error", f"{who} {sysid}{on} refused ({why}): its "
                      "packets are ignored", sysid)]

    def back(self, t: float, s: VehicleState) -> Event:
        """A lost vehicle is heard again at mission time `t` (s), by a packet other than its
        heartbeat: alive from now, in the mode of its last heartbeat."""
        s.alive = True
        s.seen = t
        return Event(t, EventKind.BACK, "info", f"vehicle {s.sysid} back ({s.mode})", s.sysid)

    def rebooted(self, t: float, s: VehicleState) -> Event:
        """The event of a vehicle whose time_boot_ms restarted (the updater flagged it)."""
        s.rebooted = False
        return Event(t, EventKind.REBOOTED, "warn", f"vehicle {s.sysid} rebooted (its "
                     "time_boot_ms restarted)", s.sysid)

    def receive(self, t: float, msg, where: str | None = None, id_offset: int = 0,
                ) -> tuple[VehicleState | None, list[Event]]:
        """Apply the rules to a pymavlink message seen at mission time `t` (s): a vehicle's
        HEARTBEAT (see `heartbeat`), a STATUSTEXT (its event). Returns the state of the vehicle
        it speaks for (None for a ground station, a component without an autopilot, another
        component, or a vehicle not heard yet) and the events. The vehicle is named by its
        fleet id, its network's `id_offset` plus its system id."""
        sysid, compid = msg.get_srcSystem() + id_offset, msg.get_srcComponent()
        if msg.get_type() == "HEARTBEAT":
            if not is_vehicle(msg.type, msg.autopilot):
                return None, self.not_vehicle(t, sysid, msg.type, where)
            return self.heartbeat(t, sysid, compid, msg.base_mode, msg.custom_mode, where,
                                  msg.system_status, msg.type)
        s = self.speaker(sysid, compid)
        if s is None:
            if sysid not in self.states:
                self.stray(sysid)
            return None, []
        s.packets += 1
        events = [self.back(t, s)] if not s.alive else []
        s.seen = t
        if msg.get_type() == "STATUSTEXT":
            events.append(statustext_event(t, sysid, msg.severity, msg.text))
        return s, events

    def expire(self, t: float) -> list[Event]:
        """Mark lost every vehicle not heard at all for LOST_AFTER s at mission time `t`.

        It runs every housekeeping (50 times a second): it scans the vehicles only once the
        oldest heard at the last scan may be lost (or the time went back)."""
        if self._scanned <= t < self._quiet_until:
            return []
        events, oldest = [], math.inf
        for s in self.states.values():
            if not s.alive:
                continue
            if t - s.seen > LOST_AFTER:
                s.alive = False
                events.append(Event(t, EventKind.LOST, "warn", f"vehicle {s.sysid} lost: "
                                    f"nothing heard for {t - s.seen:.1f} s", s.sysid))
            elif s.seen < oldest:
                oldest = s.seen
        self._scanned, self._quiet_until = t, min(oldest, t) + LOST_AFTER  # or joins after t
        return events


def status_event(t: float, sysid: int, system_status: int) -> Event:
    """The event of a vehicle whose heartbeat's MAV_STATE entered or left FAILSAFE."""
    name = mavlink_state_name(system_status)
    if system_status in FAILSAFE:
        return Event(t, EventKind.FAILSAFE, "error", f"vehicle {sysid} reports {name}", sysid)
    return Event(t, EventKind.FAILSAFE, "info", f"vehicle {sysid} reports {name} again", sysid)


def mavlink_state_name(system_status: int) -> str:
    """"CRITICAL" for MAV_STATE_CRITICAL, and so on; the number for an unknown state."""
    entry = mavlink.enums["MAV_STATE"].get(system_status)
    return entry.name.removeprefix("MAV_STATE_") if entry is not None else str(system_status)
