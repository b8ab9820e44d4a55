"""Faults a test can inject into the fake aircraft, on a schedule of simulation time.

Link drops (`Fault`), a pilot's or failsafe's mode switch (`ModeSwitch`), commands refused
(`Reject`, applied by the vehicle as commands arrive) and messages the autopilot reports
(`Text`, a STATUSTEXT such as ArduPilot's "GPS Glitch" at MAV_SEVERITY_CRITICAL). `Schedule`
applies the timed ones after every physics step.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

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


class Schedule:
    """The timed faults of a run; `apply(server)` after each physics step carries out what has
    come due (and keeps each vehicle's silence as its faults say)."""

    def __init__(self, faults=(), switches=(), texts=()) -> None:
        self.faults = tuple(faults)
        self._events = sorted([(sw.at, "mode", sw) for sw in switches]
                              + [(tx.at, "text", tx) for tx in texts], key=lambda e: e[0])

    def apply(self, srv) -> None:
        """Carry out on `srv` (a fakes.server.Server) every fault due at its time."""
        for f in self.faults:
            i = f.sysid - 1
            if not 0 <= i < srv.fleet.n:
                continue
            silent = f.silent_at <= srv.t < f.back_at
            if silent != srv.silent[i]:
                srv.silent[i] = silent
                log.info("sysid %d %s at t=%.2f s", f.sysid, "silent" if silent else "back", srv.t)
        while self._events and srv.t >= self._events[0][0]:
            _, kind, item = self._events.pop(0)
            if not 1 <= item.sysid <= len(srv.vehicles):
                continue
            vehicle = srv.vehicles[item.sysid - 1]
            if kind == "mode":
                log.info("sysid %d switched to mode %d at t=%.2f s", item.sysid, item.mode, srv.t)
                vehicle.set_mode(item.mode)
            else:
                vehicle.text(item.severity, item.text)

