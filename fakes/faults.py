"""Faults a test can inject into the fake aircraft, on a schedule of simulation time.

Link drops (`Fault`), a pilot's or failsafe's mode switch (`ModeSwitch`), commands refused
(`Reject`, applied by the vehicle as commands arrive), messages the autopilot reports (`Text`,
a STATUSTEXT such as ArduPilot's "GPS Glitch" at MAV_SEVERITY_CRITICAL), wild telemetry
(`Wild`: values no aircraft reports, as a corrupted link or a forger sends), a forced disarm
(`Disarm`), a failsafe's heartbeat status (`Status`), an autopilot
reboot (`Reboot`: silent while it restarts, then its time_boot_ms from 0, its streams back to the
heartbeat alone and its ground station forgotten, as ArduPlane after a reset) and a late
power-on (`PowerOn`: nothing heard of it before). `Schedule` applies the timed ones after every
physics step. Times are seconds of the fakes' simulation time since they started; a mode
switch, a text, a disarm, a status, a landing or wild telemetry with `after_guided` counts from
the vehicle's first GUIDED instead (mid-flight however long its ground station took to start).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

from fakes.aircraft import GUIDED

log = logging.getLogger("fakes")


@dataclass(frozen=True)
class Fault:
    """Vehicle sysid is silent (no packets either way) from silent_at to back_at, sim seconds."""

    sysid: int
    silent_at: float
    back_at: float = math.inf


@dataclass(frozen=True)
class ModeSwitch:
    """At sim time `at` vehicle sysid switches itself to Plane mode `mode`, as a pilot with an
    RC transmitter or a failsafe would."""

    sysid: int
    at: float
    mode: int
    after_guided: bool = False


@dataclass(frozen=True)
class Reject:
    """Vehicle sysid answers FAILED to its first `count` commands numbered `command`."""

    sysid: int
    command: int
    count: int = 1


@dataclass(frozen=True)
class Text:
    """At sim time `at` vehicle sysid reports `text` as a STATUSTEXT of MAV_SEVERITY `severity`
    (0 emergency ... 7 debug)."""

    sysid: int
    at: float
    severity: int
    text: str
    after_guided: bool = False


WILD_KINDS = ("clock", "attitude", "airspeed", "position", "jump", "reading")
WILD_PERIOD = 0.1  # sim seconds between wild messages while a Wild fault lasts


@dataclass(frozen=True)
class Wild:
    """From sim time `start` to `end` vehicle sysid also sends, every WILD_PERIOD, one message
    no aircraft sends, of `kind`: "clock" (SYSTEM_TIME with time_boot_ms 4294000000),
    "attitude" (ATTITUDE with yaw NaN at time_boot_ms 0xFFFFFFFF), "airspeed" (VFR_HUD
    airspeed and ground speed infinite), "position" (GLOBAL_POSITION_INT lat/lon at the int32
    limit), "jump" (GLOBAL_POSITION_INT 0.05 degrees, some 5 km, north-east of home, as a
    GPS glitch) or "reading" (NAMED_VALUE_FLOAT FIELD NaN)."""

    sysid: int
    start: float
    end: float
    kind: str
    after_guided: bool = False


def wild_message(kind: str, mav, uptime: float, home: tuple[float, float, float]):
    """The message of a `Wild` fault of `kind`, encoded with `mav`, for a vehicle `uptime`
    seconds after its boot, `home` (lat, lon degrees, alt m)."""
    ms = int(uptime * 1000)
    if kind == "clock":
        return mav.system_time_encode(0, 4294000000)
    if kind == "attitude":
        return mav.attitude_encode(0xFFFFFFFF, 0.0, 0.0, math.nan, 0.0, 0.0, 0.0)
    if kind == "airspeed":
        return mav.vfr_hud_encode(math.inf, math.inf, 0, 45, 100.0, 0.0)
    if kind == "reading":
        return mav.named_value_float_encode(ms, b"FIELD", math.nan)
    if kind == "position":
        lat = lon = 2**31 - 1
    else:  # "jump"
        lat, lon = int((home[0] + 0.05) * 1e7), int((home[1] + 0.05) * 1e7)
    return mav.global_position_int_encode(ms, lat, lon, int(home[2] * 1000) + 100000, 100000,
                                          0, 0, 0, 0)


@dataclass(frozen=True)
class Disarm:
    """At sim time `at` vehicle sysid is disarmed by force (a pilot's kill switch, ArduPilot's
    MAV_CMD_COMPONENT_ARM_DISARM with 21196): its motor stops and it is down."""

    sysid: int
    at: float
    after_guided: bool = False


@dataclass(frozen=True)
class Landed:
    """From sim time `at` vehicle sysid's EXTENDED_SYS_STATE reports MAV_LANDED_STATE_ON_GROUND
    (its land detector says it is down: a landing, or a false detection), whatever it flies."""

    sysid: int
    at: float
    after_guided: bool = False


@dataclass(frozen=True)
class Status:
    """From sim time `at` vehicle sysid's heartbeat reports MAV_STATE `state` (5 CRITICAL, as
    ArduPilot in a failsafe; 4 ACTIVE again), whatever it would report otherwise."""

    sysid: int
    at: float
    state: int
    after_guided: bool = False


@dataclass(frozen=True)
class Reboot:
    """At sim time `at` vehicle sysid's autopilot resets: silent for `down` seconds, then it
    boots (time_boot_ms from 0, streams back to the heartbeat) in Plane mode `mode`, or in the
    mode it flew (ArduPilot's in-flight watchdog recovery) when `mode` is None."""

    sysid: int
    at: float
    mode: int | None = None
    down: float = 2.0


@dataclass(frozen=True)
class PowerOn:
    """Vehicle sysid is powered on at sim time `at`: nothing is heard of it before, and its
    time_boot_ms starts then."""

    sysid: int
    at: float


class Schedule:
    """The timed faults of a run; `apply(server)` after each physics step carries out what has
    come due (and keeps each vehicle's silence as its faults say)."""

    def __init__(self, faults=(), switches=(), texts=(), reboots=(), power_ons=(),
                 wilds=(), disarms=(), statuses=(), landings=()) -> None:
        # (sysid, from, until): the vehicle is silent (no packet either way) from..until
        self.quiet = ([(f.sysid, f.silent_at, f.back_at) for f in faults]
                      + [(r.sysid, r.at, r.at + r.down) for r in reboots]
                      + [(p.sysid, -math.inf, p.at) for p in power_ons])
        events = ([(sw.at, "mode", sw) for sw in switches]
                  + [(tx.at, "text", tx) for tx in texts]
                  + [(r.at + r.down, "boot", r) for r in reboots]
                  + [(p.at, "boot", p) for p in power_ons]
                  + [(d.at, "disarm", d) for d in disarms]
                  + [(st.at, "status", st) for st in statuses]
                  + [(ld.at, "landed", ld) for ld in landings])
        # (sim time, kind, fault) in time order; those counted from a first GUIDED join it then
        self._events = sorted((e for e in events if not getattr(e[2], "after_guided", False)),
                              key=lambda e: e[0])
        self._after_guided = [e for e in events if getattr(e[2], "after_guided", False)]
        self.wilds = [w for w in wilds if not w.after_guided]
        self._next_wild = -math.inf
        self._wilds_after_guided = [w for w in wilds if w.after_guided]

    def apply(self, srv) -> None:
        """Carry out on `srv` (a fakes.server.Server) every fault due at its time."""
        t = srv.t
        if self.wilds and t >= self._next_wild:
            self._next_wild = t + WILD_PERIOD
            self._send_wild(srv, t)
        if self.quiet:
            silent = srv.silent.copy()
            silent[:] = False
            for sysid, start, end in self.quiet:
                if 1 <= sysid <= srv.fleet.n and start <= t < end:
                    silent[sysid - 1] = True
            for i in (silent != srv.silent).nonzero()[0]:
                log.info("sysid %d %s at t=%.2f s", i + 1, "silent" if silent[i] else "back", t)
            srv.silent[:] = silent
        if self._after_guided or self._wilds_after_guided:
            self._start_after_guided(srv, t)
        while self._events and t >= self._events[0][0]:
            _, kind, item = self._events.pop(0)
            if not 1 <= item.sysid <= len(srv.vehicles):
                continue
            vehicle = srv.vehicles[item.sysid - 1]
            if kind == "mode":
                log.info("sysid %d switched to mode %d at t=%.2f s", item.sysid, item.mode, t)
                vehicle.set_mode(item.mode)
            elif kind == "boot":
                log.info("sysid %d boots at t=%.2f s", item.sysid, t)
                srv.boot(item.sysid - 1, heartbeat_only=isinstance(item, Reboot))
                if getattr(item, "mode", None) is not None:
                    vehicle.set_mode(item.mode)
            elif kind == "disarm":
                log.info("sysid %d disarmed by force at t=%.2f s", item.sysid, t)
                srv.fleet.set_armed(item.sysid - 1, False)
                srv.fleet.airborne[item.sysid - 1] = False
            elif kind == "landed":
                log.info("sysid %d reports it has landed at t=%.2f s", item.sysid, t)
                srv.landed[item.sysid - 1] = True
            elif kind == "status":
                log.info("sysid %d reports MAV_STATE %d at t=%.2f s", item.sysid, item.state, t)
                srv.status[item.sysid - 1] = item.state
            else:
                vehicle.text(item.severity, item.text)

    def _start_after_guided(self, srv, t: float) -> None:
        """Schedule the faults of each vehicle that has just entered GUIDED, from now."""
        mode, n = srv.fleet.mode, len(srv.vehicles)
        waiting = {e[2].sysid for e in self._after_guided} | {
            w.sysid for w in self._wilds_after_guided}
        guided = {i for i in waiting if 1 <= i <= n and mode[i - 1] == GUIDED}
        for w in [w for w in self._wilds_after_guided if w.sysid in guided]:
            self._wilds_after_guided.remove(w)
            self.wilds.append(replace(w, start=t + w.start, end=t + w.end, after_guided=False))
        due = [e for e in self._after_guided if e[2].sysid in guided]
        if due:
            self._after_guided = [e for e in self._after_guided if e[2].sysid not in guided]
            self._events = sorted(self._events + [(t + at, kind, item) for at, kind, item in due],
                                  key=lambda e: e[0])

    def _send_wild(self, srv, t: float) -> None:
        for w in self.wilds:
            if w.start <= t < w.end and 1 <= w.sysid <= len(srv.vehicles):
                v = srv.vehicles[w.sysid - 1]
                srv.send(v, wild_message(w.kind, v.mav, srv.uptime(w.sysid - 1), srv.home))
