"""Telling people about dropped telemetry without flooding the log.

`BadData` turns the StateUpdater's rejections (fleet.link.sanity) into events: the first
reading a vehicle sends that breaks a rule is reported at once, with the rule; after that a
vehicle's dropped readings are summed and reported at most once per REPORT_EVERY seconds of
mission time, so a link spewing garbage at 3000 packets/s costs the log one line per period.
"""

from __future__ import annotations

from fleet.link.state import VehicleState
from fleet.records import Event, EventKind

REPORT_EVERY = 10.0  # s of mission time between reports of one vehicle's dropped readings


class BadData:
    """The reports of dropped readings, per vehicle (see the module docstring)."""

    def __init__(self) -> None:
        self._reported_at: dict[int, float] = {}
        self._since: dict[int, int] = {}

    def report(self, rejections: list[tuple[VehicleState, str, str]], now: float
               ) -> list[Event]:
        """Events for `rejections` ((state, message name, why) as the updater lists them) at
        mission time `now`; the list is emptied (each rejection is reported once)."""
        events = []
        for s, name, why in rejections:
            sysid = s.sysid
            last = self._reported_at.get(sysid)
            if last is not None and now - last < REPORT_EVERY:
                self._since[sysid] = self._since.get(sysid, 0) + 1
                continue
            more = self._since.pop(sysid, 0)
            earlier = f" ({more} more dropped in the last {now - last:.0f} s)" if more else ""
            self._reported_at[sysid] = now
            events.append(Event(now, EventKind.BAD_DATA, "warn",
                                f"vehicle {sysid}: dropped {name} ({why}){earlier}", sysid))
        rejections.clear()
        return events
