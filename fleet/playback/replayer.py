"""Replay a telemetry log (.tlog): rebuild the station's view tick by tick.

The packets come from `fleet.tlog_reader.TlogReader`, which survives truncated and damaged logs.
`Replayer` applies the packets in order to the same `StateUpdater` the link uses, so at every
command burst (the consecutive SET_ATTITUDE_TARGET packets the station sends in one control
tick) it holds exactly the telemetry the station had. Mission time runs on a `VehicleClock`
fed by the vehicles' time_boot_ms against the tlog's timestamps, as the live link's clock is,
and t = 0 is the first command burst, as the live recording's t = 0 is the first tick. The
heartbeat, loss and STATUSTEXT rules are the live link's (`fleet.link.protocol.Roster`), so the
events are the station's. It logs to anything with the `fleet.record.recorder.Recorder` methods;
with a `Recompute` it re-runs the controller at each burst ("recomputed" beside the decoded
"recorded" commands).

A station that paces its commands (fleet.link.pacing) records each control tick in the tlog
(fleet.link.ticklog): then a tick is that record, with the vehicles it flew, the tick's time and
the stamp the reports' ages were measured to, so the replay carries each report forward exactly as
the station did (fleet.core.predict) with the turn rates the recorded commands asked for. The
"recorded" commands are then those in effect at each tick (sent then or held from before), and a
recompute paces its own through the same rules, so with the same mission both are equal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.core.controller import SwarmController
from fleet.core.sensor import Sensor
from fleet.link import geo, ticklog
from fleet.link.admit import AdmitPolicy
from fleet.link.clock import VehicleClock
from fleet.link.pacing import TurnPacing
from fleet.link.protocol import (
    GCS_SYSID,
    HOUSEKEEPING,
    STALE_AFTER,
    Roster,
)
from fleet.link.rejections import BadData
from fleet.link.snapshot import best_speeds, link_frame, telemetry
from fleet.link.state import StateUpdater, VehicleState
from fleet.link.turns import REJOINING_MARK, TurnConfig
from fleet.playback.ticks import RecordedTicks, decode_turn_rates
from fleet.records import ControlFrame, Event, EventKind

# the events after which the station sends a vehicle its next turn command at once
FORGETS = frozenset({EventKind.JOINED, EventKind.LOST, EventKind.BACK, EventKind.REBOOTED})
SAMPLE_PERIOD = 0.1  # s of vehicle time between frames of a log without command bursts


@dataclass(frozen=True)
class Recompute:
    """What a replay re-runs on the recorded telemetry: the controller (a fresh one, with the
    gain and profile to try), and the model sensor, or None to use the vehicles' own recorded
    readings; for a log with tick records, the turn commands (`turns`) and their pacing
    (a fresh one, as the mission's link budget sets it)."""

    controller: SwarmController
    sensor: Sensor | None
    turns: TurnConfig | None = None
    pacing: TurnPacing | None = None


@dataclass
class ReplaySummary:
    """What a replay found. Times: `duration` seconds of vehicle time from the first to the
    last packet, `wall_span` seconds between the first and last tlog timestamps."""

    packets: int = 0
    vehicles: list[int] = field(default_factory=list)
    ticks: int = 0
    duration: float = 0.0
    wall_span: float = 0.0
    last_timestamp: float = math.nan
    recomputed: bool = False
    bad_readings: dict[int, int] = field(default_factory=dict)
    strays: dict[int, int] = field(default_factory=dict)


class Replayer:
    """Turns a tlog's packets, in order, into the recorder's frames, link states and events.

    Args:
        recorder: has log_frame, log_links, log_event, log_commanded, links_due (a Recorder).
        origin: (lat, lon) degrees of the ENU frame, or None: the first reported position.
        clock_rate: the vehicles' speed-up the replay clock starts from.
        recompute: the controller (and sensor) to re-run at every burst, or None.
        policy: the live run's admission rule (fleet.link.admit; a tlog has no endpoints, so
            only the system ids named count); default any aircraft.
    """

    def __init__(self, recorder, origin: tuple[float, float] | None = None,
                 clock_rate: float = 1.0, recompute: Recompute | None = None,
                 policy: AdmitPolicy | None = None) -> None:
        self.recorder = recorder
        self.recompute = recompute
        self.roster = Roster(policy)
        self.states: dict[int, VehicleState] = self.roster.states
        self.summary = ReplaySummary(recomputed=recompute is not None)
        self._wall = 0.0
        self._now = 0.0
        self._ts0: float | None = None
        self._stamp_us = 0
        # Positions need the ENU origin; until it is known, the rest is applied without one.
        self._updater = StateUpdater(None if origin is None else geo.LocalFrame(*origin))
        self._origin_known = origin is not None
        self._bad = BadData()
        self.clock = VehicleClock(initial_rate=clock_rate, wall=lambda: self._wall)
        self._gcs: set[int] = {GCS_SYSID}
        self._burst: list = []
        self._burst_now = self._burst_wall = 0.0  # mission time, wall: last packet before a burst
        self._t0: float | None = None  # replay-clock time of t = 0
        self._wall_t0 = 0.0
        self._stamp0: float | None = None  # the station's clock stamp of the first burst
        self._shift = 0.0  # station clock minus replay clock, from the latest burst
        self._pending: list = []  # (kind, record) before t0 is known
        self._next_housekeeping = 0.0
        self._next_sample = 0.0
        self._ticks = RecordedTicks(self)  # a log with tick records (fleet.link.ticklog)

    # ---- per packet ------------------------------------------------------------------------

    def feed(self, ts: float, msg, id_offset: int = 0) -> None:
        """Apply one packet with its tlog timestamp `ts` (seconds since the epoch), read from
        the log of the network with `id_offset` (its vehicles are fleet ids offset + sysid)."""
        if self._ts0 is None:
            self._ts0 = ts
        self.summary.packets += 1
        self._wall = ts - self._ts0
        self._stamp_us = round(ts * 1e6)  # the tlog's own microseconds
        src = msg.get_srcSystem()
        kind = msg.get_type()
        if src in self._gcs:
            if kind == "SET_ATTITUDE_TARGET":
                self._command(msg, msg.target_system + id_offset)
                return
            if kind == "TUNNEL" and (record := ticklog.decode(msg, id_offset)) is not None:
                if self._burst:
                    self._close_burst()
                self._ticks.record(record, self._stamp_us)
                return
        elif kind == "HEARTBEAT" and msg.type == mavlink.MAV_TYPE_GCS:
            self._gcs.add(src)
        if self._burst:
            self._close_burst()
        if self._ticks.open:
            self._ticks.close()
        now = self._now = self.clock.now()  # when the link saw it, as its `seen`
        if src not in self._gcs:
            self._vehicle_packet(src + id_offset, kind, msg, now, id_offset)
        # The station's tick began right after the last packet it read before the burst.
        self._burst_now, self._burst_wall = now, self._wall
        if now >= self._next_housekeeping:
            self._housekeeping(now)

    def _vehicle_packet(self, src: int, kind: str, msg, now: float, id_offset: int) -> None:
        """A vehicle's packet (from fleet id `src`), by the live link's rules
        (fleet.link.protocol)."""
        was_alive = src in self.states and self.states[src].alive
        s, events = self.roster.receive(now, msg, id_offset=id_offset)
        self._events(events)
        if s is None:
            return
        if kind == "HEARTBEAT":
            if not was_alive:
                self._links(now, force=True)
            return
        if kind == "GLOBAL_POSITION_INT" and not self._origin_known:
            if not (abs(msg.lat) <= 900_000_000 and abs(msg.lon) <= 1_800_000_000):
                return  # no place on the Earth: no origin (fleet.link.sanity drops it too)
            self._updater = StateUpdater(geo.LocalFrame(msg.lat * 1e-7, msg.lon * 1e-7))
            self._origin_known = True
        self._updater.stamp = self._stamp_us
        reported = self._updater.apply(s, msg, now, self._wall)
        if self._updater.rejections:
            self._events(self._bad.report(self._updater.rejections, now))
        if reported is not None:
            self.clock.observe(src, reported, self._wall)
            if s.rebooted:
                self._events([self.roster.rebooted(now, s)])

    def _command(self, msg, target: int) -> None:
        """A turn command the station sent to fleet id `target`: one of this tick's burst."""
        if self._ticks.open:
            self._ticks.command(msg, target)
            return
        if self._burst and (msg.time_boot_ms != self._burst[0][0].time_boot_ms
                            or any(t == target for _, t in self._burst)):
            self._close_burst()
        self._burst.append((msg, target))

    def _housekeeping(self, now: float) -> None:
        self._next_housekeeping = now + HOUSEKEEPING
        lost = self.roster.expire(now)
        self._events(lost)
        if lost:
            self._links(now, force=True)
        if self._t0 is None and now >= self._next_sample and self.states:
            self._next_sample = now + SAMPLE_PERIOD
            self._sample(now)

    # ---- records ---------------------------------------------------------------------------

    def _events(self, events: list[Event]) -> None:
        for e in events:
            if (e.vehicle is not None and e.kind in FORGETS and self.recompute is not None
                    and self.recompute.pacing is not None):
                self.recompute.pacing.forget([e.vehicle])  # as the station's pacing does
            if self._t0 is None:
                self._pending.append(("event", e))
            else:
                self.recorder.log_event(e.at(self._since(e.t_vehicle)))

    def _links(self, t: float, force: bool = False) -> None:
        """Log every vehicle's link state: on a change (`force`), else when one is due."""
        if not force and (self._t0 is None or not self.recorder.links_due(self._since(t))):
            return
        frame = link_frame([self.states[i] for i in sorted(self.states)], t)
        if self._t0 is None:
            self._pending.append(("links", frame))
            return
        self.recorder.log_links(replace(frame, t_vehicle=self._since(t)))

    def _sample(self, now: float) -> None:
        """A frame of the fresh vehicles, for a log the station never commanded from."""
        states = [s for _, s in sorted(self.states.items())
                  if s.alive and now - s.seen_position < STALE_AFTER and np.isfinite(s.heading)]
        if states:
            self._pending.append(("sample", self._frame(now, self._wall, states, None)))

    def _frame(self, t: float, wall: float, states: list[VehicleState], omega) -> ControlFrame:
        n = len(states)
        snap = telemetry(states, t)  # the arrays the station's tick took from its link
        return ControlFrame(
            t_vehicle=t, t_wall=wall, ids=snap.ids, positions=snap.positions,
            headings=snap.headings, altitudes=snap.altitudes, values=snap.values,
            centroid=snap.positions.mean(axis=0) if n else np.full(2, np.nan),
            l_hat=np.full(2, np.nan), m_d=np.full(2, np.nan), m_d_valid=False,
            delta=np.full(n, np.nan), omega=np.full(n, np.nan) if omega is None else omega,
        )

    def _start(self, t0: float, wall0: float, bursts: bool) -> None:
        """t = 0 from here: flush what waited for it (the samples only without bursts)."""
        self._t0, self._wall_t0 = t0, wall0
        for kind, record in self._pending:
            if kind == "event":
                self.recorder.log_event(replace(record, t_vehicle=record.t_vehicle - t0))
            elif kind == "links":
                self.recorder.log_links(replace(record, t_vehicle=record.t_vehicle - t0))
            elif not bursts:
                self.recorder.log_frame(replace(record, t_vehicle=record.t_vehicle - t0,
                                                t_wall=record.t_wall - wall0))
        self._pending = []

    def _since(self, t: float) -> float:
        """Seconds since t = 0 of replay-clock time t, on the station's clock when known."""
        return t - self._t0 + self._shift

    def _follow_station(self, now: float, stamp: float) -> None:
        """Adopt the station's own clock, stamped into each burst (time_boot_ms, its mission
        time in ms): it is the clock the live ticks were timed by. The replay clock, refitted
        from the same reports at slightly different moments, drifts from it by tens of ms;
        between bursts it only interpolates. Logs without stamps keep the replay clock."""
        if stamp <= 0.0:
            return
        if self._stamp0 is None:
            self._stamp0 = stamp
        elif stamp - self._stamp0 < self._since(now) - 1.0:  # not a clock: stop following it
            return
        self._shift = (stamp - self._stamp0) - (now - self._t0)

    def tick_clock(self, t: float) -> tuple[float, float]:
        """(replay-clock time, wall s since t = 0) of a recorded tick at mission time `t`, the
        station's own clock, which the replay follows from here."""
        now, wall = self._burst_now, self._burst_wall
        if self._t0 is None:
            self._start(now, wall, bursts=True)
        self._follow_station(now, t)
        return now, wall - self._wall_t0

    def tick_links(self, now: float) -> None:
        """After a tick's frame: the link states, when they are due."""
        self._links(now)

    def _close_burst(self) -> None:
        burst, self._burst = self._burst, []
        now, wall = self._burst_now, self._burst_wall
        if self._t0 is None:
            self._start(now, wall, bursts=True)
        self._follow_station(now, burst[0][0].time_boot_ms * 1e-3)
        t = self._since(now)
        # The swarm's sums only: a vehicle flying back into the formation is marked apart.
        sent = [(m, self.states.get(target)) for m, target in burst
                if m.thrust != REJOINING_MARK]
        sent = [(m, s) for m, s in sent if s is not None and np.isfinite(s.position[0])]
        if not sent:
            return
        self.summary.ticks += 1
        states = [s for _, s in sent]
        omega = decode_turn_rates([m for m, _ in sent], best_speeds(states))
        frame = self._frame(t, wall - self._wall_t0, states, omega)
        if self.recompute is not None:
            frame = self._recompute(frame)
        self.recorder.log_frame(frame)
        self.recorder.log_commanded(t, frame.ids, omega, label="recorded")
        self._links(now)

    def _recompute(self, frame: ControlFrame) -> ControlFrame:
        """The recomputed frame of a burst's telemetry, with the recorded commands' omega."""
        sensor = self.recompute.sensor
        values = frame.values if sensor is None else sensor.read(frame.positions,
                                                                  frame.altitudes)
        usable = np.isfinite(values)
        ids = frame.ids[usable]
        new, events = self.recompute.controller.tick(
            frame.t_vehicle, frame.t_wall, ids, frame.positions[usable], frame.headings[usable],
            frame.altitudes[usable], values[usable])
        for e in events:
            self.recorder.log_event(e)
        self.recorder.log_commanded(frame.t_vehicle, ids, new.omega, label="recomputed")
        return replace(new, omega=frame.omega[usable])

    def finish(self) -> ReplaySummary:
        """Close the last burst and return the summary (call once, after the last packet)."""
        if self._ticks.open:
            self._ticks.close()
        if self._burst:
            self._close_burst()
        if self._t0 is None:
            first = next((r.t_vehicle for k, r in self._pending if k == "sample"), 0.0)
            wall = next((r.t_wall for k, r in self._pending if k == "sample"), 0.0)
            self._start(first, wall, bursts=False)
        sm = self.summary
        sm.vehicles = sorted(self.states)
        sm.bad_readings = {i: s.rejected for i, s in sorted(self.states.items()) if s.rejected}
        sm.strays = dict(sorted(self.roster.strays.items()))
        sm.duration = self.clock.now()
        sm.wall_span = self._wall
        if self._ts0 is not None:
            sm.last_timestamp = self._ts0 + self._wall
        return sm
