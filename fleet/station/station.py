"""The mission sequence: wait for the vehicles, admit them, seek, end.

The station wires the link (MAVLink), the sensor model, the controller (the paper's law) and the
recorder, and keeps one `fleet.station.vehicle.Vehicle` per aircraft. Every vehicle goes through
admission (`fleet.station.admission`) when it first appears and again whenever it reappears,
reboots or stops sending positions; it joins the sums once inside the formation
(`fleet.station.formation`). It runs on the vehicles' clock: the control rate, hold times and
the mission duration are seconds of vehicle time, so a fake at --speedup 20 and SITL at
--speedup 1 fly the same mission. A fault in one vehicle (lost link, rejected command) never
stops the others.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

import numpy as np

from fleet.core.controller import SwarmController
from fleet.core.onboard import OnboardStats
from fleet.core.sensor import Sensor
from fleet.errors import CommandRejected, LinkError
from fleet.link import traffic
from fleet.link.actions import Action
from fleet.link.link import Link
from fleet.link.pacing import TurnPacing
from fleet.link.protocol import PlaneMode
from fleet.link.snapshot import link_frame
from fleet.link.turns import TurnConfig, Turns
from fleet.records import Event, EventKind
from fleet.station.admission import Admission
from fleet.station.config import StationConfig
from fleet.station.ending import end_mission
from fleet.station.summary import Summary, TickStat
from fleet.station.swarm import Swarm
from fleet.station.vehicle import ADMITTING, Phase, Vehicle
from fleet.station.windwatch import WindWatch

log = logging.getLogger(__name__)

# s of vehicle time the start waits for three admissions (their steps retried meanwhile), and
# then for the rest
SETTLE_LIMIT = 60.0
SETTLE_GRACE = 10.0
PROGRESS_WALL = 0.02  # wall s between passes over the admissions (each reads every vehicle)


class Station:
    """Flies the mission `config` over `link` with `controller`, logging to `recorder`.

    Args:
        config: the mission sequence's parameters.
        link: an open Link to the vehicles.
        controller: the control law and its state.
        sensor: the model sensor (used unless the config reads the vehicles' own sensors).
        turns: how turn rates become commands.
        recorder: receives frames, link states and events (a fleet.record.recorder.Recorder),
            or None.
        on_event: called with every Event (times relative to the first control tick, NaN
            before it), e.g. to print them.
        watchdog: returns None while the vehicles' simulator runs, else why it stopped (the
            fakes' process); checked while waiting and at every tick.
        on_phase: called with "seeking" when the control loop starts and "ending" when it
            stops (before the end mode is sent), e.g. to time the seeking phase.
    """

    def __init__(self, config: StationConfig, link: Link, controller: SwarmController,
                 sensor: Sensor, turns: TurnConfig, recorder=None, *,
                 on_event: Callable[[Event], None] | None = None,
                 watchdog: Callable[[], str | None] | None = None,
                 on_phase: Callable[[str], None] | None = None):
        self.config = config
        self.link = link
        self.action = Action(link)
        self.controller = controller
        self.recorder = recorder
        self.on_event = on_event
        self.watchdog = watchdog
        self.on_phase = on_phase
        self.vehicles: dict[int, Vehicle] = {}
        self.admission = Admission(self.action, link.states, config, self._emit)
        plan = config.plan
        self.pacing = TurnPacing(plan.command_step, plan.command_spacing,
                                 slack=1.0 / config.rate_hz)
        self.swarm = Swarm(self, Turns(link, turns, self.pacing), sensor)
        self._rejected = 0
        self.ending = False  # the end mode is being sent: no admission goes on
        self._t0: float | None = None  # link-clock time of the first tick (t = 0)
        self._early: list[Event] = []  # events before t = 0, for the recorder
        self._next_progress = 0.0  # monotonic wall time of the next pass over the admissions
        self._wall0 = time.monotonic()
        self.ticks = 0
        self.tick_stats: list[TickStat] = []
        self.last_frame = None
        self.onboard = OnboardStats()  # under consensus (fleet.core.onboard)
        self.windwatch = WindWatch(self)  # what the wind means for the mission
        self._first_distance: float | None = None
        self._unconfirmed: dict[int, str] = {}

    # ---- events ----------------------------------------------------------------------------

    def _emit(self, events: list[Event]) -> None:
        """Apply, count, print and record events stamped with the link's clock. t = 0 is the
        first control tick: before it events are printed without a time and recorded, once
        t = 0 is known, at negative times (as a replay of the tlog does)."""
        for e in events:
            seeking = self._t0 is not None
            if self.on_event is not None:
                self.on_event(e.at(e.t_vehicle - self._t0 if seeking else math.nan))
            if self.recorder is not None:
                if seeking:
                    self.recorder.log_event(e.at(e.t_vehicle - self._t0))
                else:
                    self._early.append(e)
            self._react(e)  # after: the events it causes follow it

    def _react(self, e: Event) -> None:
        """What an event means for the vehicles' lifecycles and the counts."""
        if e.kind is EventKind.REJECTED:
            self._rejected += 1
        if e.vehicle is None or e.kind not in (EventKind.JOINED, EventKind.LOST,
                                               EventKind.BACK, EventKind.REBOOTED):
            return
        v = self.vehicle(e.vehicle)
        self.pacing.forget([v.sysid])  # its next turn command goes at once
        if e.kind is EventKind.LOST:
            v.lost()
            self.link.commands.cancel(v.sysid)  # nobody will answer them
        elif e.kind is EventKind.BACK:
            v.heard_again()
            self.admission.begin(v, e.t_vehicle, "is back")
        elif e.kind is EventKind.JOINED:
            self.admission.begin(v, e.t_vehicle, "joined")
        elif not v.admitting:  # rebooted: its streams and perhaps its mode are gone
            self.admission.begin(v, e.t_vehicle, "rebooted")

    def note(self, kind: EventKind, level: str, text: str, sysid: int | None = None) -> None:
        """Emit one event of the station's own, now."""
        self._emit([Event(self.link.clock.now(), kind, level, text, sysid)])

    def _check_watchdog(self) -> None:
        failure = self.watchdog() if self.watchdog is not None else None
        if failure:
            raise LinkError(failure)

    def _start_clock(self, now: float) -> None:
        """Make link-clock time `now` t = 0 and record the events that waited for it."""
        self._t0 = now
        if self.recorder is not None:
            for e in self._early:
                self.recorder.log_event(e.at(e.t_vehicle - now))
        self._early = []

    def poll(self, timeout: float) -> None:
        """Let the link read and keep house for up to `timeout` wall seconds, apply its events
        and move every admission on."""
        self._emit(self.link.poll(timeout))
        if self.ending:
            return
        wall = time.monotonic()
        if wall < self._next_progress:  # every few ms is soon enough, and N = 200 polls often
            return
        self._next_progress = wall + PROGRESS_WALL
        now = self.link.clock.now()
        for v in list(self.vehicles.values()):
            if v.admitting:
                self.admission.progress(v, now)

    def vehicle(self, sysid: int) -> Vehicle:
        """The record of `sysid`, made on first sight: vehicle i of the expected ones flies
        layer i - 1, others the layers above them in the order they appear."""
        v = self.vehicles.get(sysid)
        if v is None:
            cfg = self.config
            extra = sum(1 for i in self.vehicles if not 1 <= i <= cfg.expected)
            index = sysid - 1 if 1 <= sysid <= cfg.expected else cfg.expected + extra
            v = self.vehicles[sysid] = Vehicle(sysid, cfg.layer(index))
        return v

    # ---- the sequence ----------------------------------------------------------------------

    def run(self) -> Summary:
        """Fly the whole mission; returns the summary. Raises LinkError when fewer than three
        vehicles answer before the deadline, CommandRejected when fewer than three accept
        GUIDED; the vehicles are sent the end mode however the run ends."""
        self._warn_noiseless_guidance()
        self._wait_for_vehicles()
        self.note(EventKind.SETUP, "info", self.config.plan.describe())
        try:
            self._settle()
            guided = [i for i in self.link.ids()
                      if self.link.states[i].custom_mode == PlaneMode.GUIDED]
            if len(guided) < 3:
                raise CommandRejected(
                    f"only {len(guided)} vehicles {guided} accepted GUIDED; at least 3 are "
                    "needed (see the events above for what the others answered)")
            reason = self._seek()
        except BaseException as exc:
            # Leave the aircraft flying something safe before the station lets go of them.
            what = "interrupted" if isinstance(exc, KeyboardInterrupt) else f"stopped: {exc}"
            if self._t0 is None:
                self._start_clock(self.link.clock.now())
            self.note(EventKind.STOPPED, "warn", what)
            self._unconfirmed = end_mission(self, patient=not isinstance(exc, KeyboardInterrupt))
            raise
        self._unconfirmed = end_mission(self)
        return self._summary(reason)

    def _warn_noiseless_guidance(self) -> None:
        """The noise-robust L_hat and the search read the readings' noise: without it they
        change nothing, which a mission asking for them should hear of."""
        g = self.controller.config.guidance
        if g is not None and g.noise_std == 0:
            self.note(EventKind.SETUP, "warn",
                      f"[control] filter = {g.filter!r} and search = {g.search!r} need the "
                      "readings' noise, but [sensor] noise_std is 0: L_hat is flown as read "
                      "and no search starts")

    def _wait_for_vehicles(self) -> None:
        """Poll until the expected vehicles are heard or `wait` wall seconds pass, each one's
        admission starting as it joins; then name the endpoints that never answered. Raises
        LinkError with fewer than three."""
        cfg = self.config
        deadline = time.monotonic() + cfg.wait
        while len(self.link.ids()) < cfg.expected and time.monotonic() < deadline:
            self.poll(0.05)
            self._check_watchdog()
        self.poll(0.0)
        self._check_watchdog()
        ids = self.link.ids()
        silent = self.link.silent_endpoints()
        if len(ids) < 3:
            raise LinkError(
                f"only {len(ids)} of {cfg.expected} vehicles answered within {cfg.wait:g} s "
                f"(endpoints: {', '.join(ep.spec for ep in self.link.endpoints)}); "
                "at least 3 are needed")
        if len(ids) < cfg.expected:
            quiet = f"; no answer on {', '.join(silent)}" if silent else ""
            self.note(EventKind.SETUP, "warn",
                      f"going on with {len(ids)} of {cfg.expected} vehicles {ids}{quiet}")

    def _settle(self) -> None:
        """Poll until every admission has come through, or at least three have and the others
        still wait SETTLE_GRACE s later (the swarm sets off together), or SETTLE_LIMIT s of
        vehicle time pass; then for the heartbeats that show GUIDED (they follow the ACK; at
        most 3 s)."""
        start = self.link.clock.now()
        three = None  # vehicle time three admissions had come through
        while (now := self.link.clock.now()) < start + SETTLE_LIMIT:
            pending = [v for v in self.vehicles.values() if v.phase in ADMITTING]
            admitted = sum(v.phase in (Phase.REJOINING, Phase.SEEKING)
                           for v in self.vehicles.values())
            if admitted >= 3 and three is None:
                three = now
            if not pending or (three is not None and now - three >= SETTLE_GRACE):
                break
            self.poll(0.02)
            self._check_watchdog()
        deadline = self.link.clock.now() + 3.0
        while self.link.clock.now() < deadline and any(
            self.link.states[i].custom_mode != PlaneMode.GUIDED for i in self.link.ids()
            if self.vehicle(i).phase in (Phase.REJOINING, Phase.SEEKING)
        ):
            self.poll(0.02)

    def _seek(self) -> str:
        """The control loop, one tick every 1/rate_hz of vehicle time until the centroid held
        within epsilon for `hold` s or the duration is reached; returns which."""
        cfg = self.config
        period = 1.0 / cfg.rate_hz
        if self.on_phase is not None:
            self.on_phase("seeking")
        self.link.roster.policy.closed = True  # from now on a newcomer is a late vehicle
        next_tick = self.link.clock.now()
        while True:
            now = self.link.clock.now()
            if now < next_tick:
                self.poll(min(self.link.clock.wall_seconds(next_tick - now), 0.05))
                continue
            next_tick += period
            if next_tick < now:  # fell behind: skip, do not burst
                next_tick = now + period
            t = self._tick(now)
            if self.controller.holding_done:
                reason = f"centroid within {cfg.epsilon:g} m for {cfg.hold:g} s"
            elif t >= cfg.duration:
                reason = f"duration {cfg.duration:g} s reached"
            else:
                continue
            if self.on_phase is not None:
                self.on_phase("ending")
            return reason

    def _tick(self, now: float) -> float:
        """One control tick at link-clock time `now`; returns its mission time t (s)."""
        # Drain what arrived while we were busy, so the snapshot is the freshest there is.
        self.poll(0.0)
        self._check_watchdog()
        wall_tick = time.monotonic()
        if self._t0 is None:
            self._start_clock(now)  # t = 0 is the first tick, as a replay's first burst
        t = now - self._t0
        frame, events, newest = self.swarm.tick(now, t, time.monotonic() - self._wall0)
        self.tick_stats.append(TickStat(t, wall_tick, newest, time.monotonic(), len(frame.ids)))
        self.ticks += 1
        self.last_frame = frame
        if self._first_distance is None and math.isfinite(frame.distance_to_source):
            self._first_distance = frame.distance_to_source
        self.windwatch.tick(t, frame.centroid, frame.distance_to_source)
        if frame.own_m_d is not None:  # each vehicle its own m_d: how far from the central
            self.onboard.add(t, frame.worst_angle, frame.comms_parts)
        self._emit([e.at(e.t_vehicle + self._t0) for e in events])
        if self.recorder is not None:
            self.recorder.log_frame(frame)
            self.recorder.log_prediction(t, self.swarm.tick_errors)
            if self.recorder.links_due(t):
                states = [self.link.states[i] for i in self.link.ids(alive_only=False)]
                self.recorder.log_links(link_frame(states, t))
        return t

    def _summary(self, reason: str) -> Summary:
        cfg, frame, ctl = self.config, self.last_frame, self.controller
        bound = None
        if self._first_distance is not None:
            bound = max(self._first_distance - cfg.epsilon, 0.0) / cfg.speed
        wind = self.windwatch.summary()
        if wind and math.isfinite(wind["ground_speed"]):  # at the ground speed the wind allows
            bound = wind["bound"] if math.isfinite(wind["bound"]) else None
        # Arrived: within epsilon for `hold` seconds, or (hold = 0) within epsilon at all.
        converged = ctl.holding_done if cfg.hold > 0 else ctl.arrived_at is not None
        flown = {i: round(v.seeking_time, 1) for i, v in sorted(self.vehicles.items())
                 if v.seeking_time > 0}
        final = {i: cfg.end_mode if i not in self._unconfirmed else v.phase.value
                 for i, v in sorted(self.vehicles.items()) if i in self.link.states}
        return Summary(
            mission=cfg.name, converged=converged, time_to_source=ctl.arrived_at,
            final_distance=frame.distance_to_source if frame is not None else math.nan,
            duration=frame.t_vehicle if frame is not None else 0.0, reason=reason,
            vehicles=list(flown), ticks=self.ticks,
            lost={i: v.losses for i, v in sorted(self.vehicles.items()) if v.losses},
            rejected=self._rejected, straight_line_bound=bound, seeking=flown,
            final=final,
            end_mode=cfg.end_mode, unconfirmed=dict(self._unconfirmed),
            bad_readings={i: s.rejected for i, s in sorted(self.link.states.items())
                          if s.rejected},
            foreign=dict(sorted(self.link.foreign.items())),
            strays=dict(sorted(self.link.roster.strays.items())),
            bad_packets=sum(ep.bad_packets for ep in self.link.endpoints),
            bad_signatures=sum(ep.bad_signatures for ep in self.link.endpoints),
            unsigned_dropped=sum(ep.unsigned_dropped for ep in self.link.endpoints),
            link=self.link_use(), consensus=self.onboard.as_dict(), wind=wind,
        )

    def link_use(self) -> dict:
        """The link plan and the bytes each way per aircraft, for the summary."""
        plan = self.config.plan
        rates = self.link.traffic.rates(self.link.clock.now(), sorted(self.vehicles))
        median = traffic.medians(rates)
        errors = self.swarm.errors
        errors = np.concatenate(errors) if errors else np.zeros(0)
        prediction = ({"median_m": float(np.median(errors)),
                       "p95_m": float(np.percentile(errors, 95)), "reports": len(errors)}
                      if len(errors) else {})
        return {
            "budget": plan.budget, "planned": plan.planned, "tick_hz": plan.tick_hz,
            "command_hz": plan.command_hz, "commands": self.pacing.sent_count,
            "per_vehicle": {i: {"up": r.up, "down": r.down} for i, r in rates.items()},
            "median": {"up": median.up, "down": median.down} if rates else {},
            "prediction": prediction,
        }
