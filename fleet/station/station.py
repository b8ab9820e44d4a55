"""The mission sequence: connect, take off if needed, GUIDED, altitude layers, seek, end.

The station wires the link (MAVLink), the sensor model, the controller (the paper's law) and the
recorder, and keeps one `fleet.station.vehicle.Vehicle` per aircraft. It runs on the vehicles'
clock: the control rate, hold times and the mission duration are seconds of vehicle time, so a
fake at --speedup 20 and SITL at --speedup 1 fly the same mission. A fault in one vehicle (lost
link, rejected command) never stops the others.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

import numpy as np

from fleet.core.controller import SwarmController
from fleet.core.sensor import Sensor
from fleet.errors import CommandRejected, LinkError
from fleet.link.actions import Action
from fleet.link.link import Link
from fleet.link.protocol import STALE_AFTER, PlaneMode
from fleet.link.state import Telemetry, link_frame
from fleet.link.turns import TurnConfig, Turns
from fleet.records import Event, EventKind
from fleet.station.config import StationConfig
from fleet.station.summary import Summary, TickStat
from fleet.station.vehicle import Phase, Vehicle

log = logging.getLogger(__name__)

TAKEOFF_MIN = 10.0  # m above home: under this a vehicle counts as on the ground
CLIMB_WINDOW = 2.0  # s of vehicle time over which a finished climb holds its altitude
TAKEOFF_DEADLINE = 180.0  # s of vehicle time for the whole take-off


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
        self.turns = Turns(link, turns)
        self.controller = controller
        self.sensor = sensor
        self.recorder = recorder
        self.on_event = on_event
        self.watchdog = watchdog
        self.on_phase = on_phase
        self.vehicles: dict[int, Vehicle] = {}
        self._rejected = 0
        self._t0: float | None = None  # link-clock time of the first tick (t = 0)
        self._early: list[Event] = []  # events before t = 0, for the recorder
        self._wall0 = time.monotonic()
        self.ticks = 0
        self.tick_stats: list[TickStat] = []
        self.last_frame = None
        self._first_distance: float | None = None

    # ---- events ----------------------------------------------------------------------------

    def _emit(self, events: list[Event]) -> None:
        """Apply, count, print and record events stamped with the link's clock. t = 0 is the
        first control tick: before it events are printed without a time and recorded, once
        t = 0 is known, at negative times (as a replay of the tlog does)."""
        for e in events:
            if e.kind is EventKind.LOST:
                self._vehicle(e.vehicle).lost()
            elif e.kind in (EventKind.BACK, EventKind.JOINED):
                self._vehicle(e.vehicle).heard()
            elif e.kind is EventKind.REJECTED:
                self._rejected += 1
            seeking = self._t0 is not None
            if self.on_event is not None:
                self.on_event(e.at(e.t_vehicle - self._t0 if seeking else math.nan))
            if self.recorder is not None:
                if seeking:
                    self.recorder.log_event(e.at(e.t_vehicle - self._t0))
                else:
                    self._early.append(e)

    def _note(self, kind: EventKind, level: str, text: str, sysid: int | None = None) -> None:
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
        """Let the link read and keep house for up to `timeout` wall seconds; apply its events."""
        self._emit(self.link.poll(timeout))

    # ---- the sequence ----------------------------------------------------------------------

    def run(self) -> Summary:
        """Fly the whole mission; returns the summary. Raises LinkError when fewer than three
        vehicles answer before the deadline, CommandRejected when fewer than three accept
        GUIDED; the vehicles are sent the end mode however the run ends."""
        cfg = self.config
        ids = self.link.wait_for_vehicles(cfg.expected, timeout=cfg.wait)
        for i, sysid in enumerate(sorted(set(ids) | set(range(1, cfg.expected + 1)))):
            self.vehicles[sysid] = Vehicle(sysid, cfg.layer(i))
        self.poll(0.0)
        self._check_watchdog()
        if len(ids) < 3:
            raise LinkError(
                f"only {len(ids)} of {cfg.expected} vehicles answered within {cfg.wait:g} s "
                f"(endpoints: {', '.join(ep.spec for ep in self.link.endpoints)}); "
                "at least 3 are needed"
            )
        if len(ids) < cfg.expected:
            self._note(EventKind.SETUP, "warn",
                       f"going on with {len(ids)} of {cfg.expected} vehicles {ids}")
        try:
            self._request_streams(ids)
            self._take_off(ids)
            now = self.link.clock.now()
            for sysid in ids:
                self._engage(self.vehicles[sysid], now)
            self._settle()
            guided = [i for i in self.link.ids() if self.link.states[i].custom_mode
                      == PlaneMode.GUIDED]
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
            self._note(EventKind.STOPPED, "warn", what)
            self._end()
            raise
        self._end()
        return self._summary(reason)

    def _request_streams(self, ids: list[int]) -> None:
        for sysid in ids:
            self.vehicles[sysid].phase = Phase.STREAMS
        handles = self.action.request_streams(self.config.stream_rates(), ids)
        self.link.wait(handles, raise_errors=False)
        for h in handles:
            if not h.ok:
                self._note(EventKind.SETUP, "warn", f"vehicle {h.sysid}: stream request "
                           f"{h.params[0]:.0f} not accepted ({h.error}); using its default "
                           "rates", h.sysid)

    def _take_off(self, ids: list[int]) -> None:
        """Take off the vehicles on the ground as a plain ArduPlane does: TAKEOFF mode, arm,
        climb to TKOFF_ALT. Done when every one is above TAKEOFF_MIN and has stopped climbing
        (its altitude changed by under 1 m over CLIMB_WINDOW s), or after TAKEOFF_DEADLINE."""
        states = self.link.states
        grounded = [i for i in ids if not states[i].armed or states[i].altitude < TAKEOFF_MIN]
        if not grounded:
            return
        self._note(EventKind.SETUP, "info", f"taking off: vehicles {grounded}")
        for step in (lambda s: self.action.set_mode(s, PlaneMode.TAKEOFF, wait=False),
                     lambda s: self.action.arm(s, wait=False)):
            self.link.wait([step(i) for i in grounded], raise_errors=False)
        history: dict[int, list[tuple[float, float]]] = {i: [] for i in grounded}
        deadline = self.link.clock.now() + TAKEOFF_DEADLINE
        while self.link.clock.now() < deadline:
            self.poll(0.05)
            now = self.link.clock.now()
            done = True
            for i in grounded:
                h = history[i]
                h.append((now, states[i].altitude))
                while h and h[0][0] < now - CLIMB_WINDOW:
                    h.pop(0)
                alts = [a for _, a in h]
                climbing = now - h[0][0] < 0.9 * CLIMB_WINDOW or max(alts) - min(alts) > 1.0
                if states[i].alive and (states[i].altitude < TAKEOFF_MIN or climbing):
                    done = False
            if done:
                return
        self._note(EventKind.SETUP, "warn",
                   f"take-off not finished within {TAKEOFF_DEADLINE:g} s; going on")

    def _vehicle(self, sysid: int) -> Vehicle:
        """The record of `sysid`; a vehicle first heard after the start gets the next layer."""
        v = self.vehicles.get(sysid)
        if v is None:
            v = self.vehicles[sysid] = Vehicle(sysid, self.config.layer(len(self.vehicles)))
        return v

    def _engage(self, v: Vehicle, now: float) -> None:
        """Ask a vehicle for GUIDED (then its altitude layer) without blocking the others."""
        if v.may_engage(now):
            v.begin(Phase.MODE, self.action.set_mode(v.sysid, PlaneMode.GUIDED, wait=False))

    def _progress(self, now: float) -> None:
        """Move every vehicle whose step's command is resolved on to its next step."""
        for v in self.vehicles.values():
            if v.step is None or not v.step.done:
                continue
            phase = v.phase
            retry = v.finish_step(now)
            if retry is not None:
                self._emit([retry])
            elif phase is Phase.MODE:
                v.begin(Phase.LAYER, self.action.change_altitude(v.sysid, v.layer, wait=False))
            elif phase is Phase.LAYER:
                v.phase = Phase.SEEKING

    def _settle(self) -> None:
        """Poll until the GUIDED and altitude commands sent so far are resolved (each command
        ends after its retries, so this is bounded), then for the heartbeats that show GUIDED
        (they follow the ACK; at most 3 s)."""
        while any(v.step is not None for v in self.vehicles.values()):
            self.poll(0.02)
            self._progress(self.link.clock.now())
        deadline = self.link.clock.now() + 3.0
        while self.link.clock.now() < deadline and any(
            self.link.states[i].custom_mode != PlaneMode.GUIDED for i in self.link.ids()
            if not self._vehicle(i).refused
        ):
            self.poll(0.02)

    def _controlled(self, now: float) -> tuple[Telemetry, np.ndarray]:
        """The telemetry snapshot and which of its vehicles fly this tick: alive, in GUIDED,
        with fresh positions. Engages those that joined late, came back, or wait for a retry;
        respects a pilot's or a failsafe's switch out of GUIDED."""
        snap = self.link.telemetry()
        guided = snap.modes == PlaneMode.GUIDED
        fresh = (snap.age < STALE_AFTER) & np.all(np.isfinite(snap.positions), axis=1)
        fresh &= np.isfinite(snap.headings)
        for sysid, ok in zip(snap.ids.tolist(), guided.tolist(), strict=True):
            v = self._vehicle(sysid)
            if ok:
                v.in_guided()
                continue
            released = v.left_guided(now, self.link.states[sysid].mode)
            if released is not None:
                self._emit([released])
            else:
                self._engage(v, now)
        return snap, guided & fresh & snap.alive

    def _readings(self, snap: Telemetry, keep: np.ndarray, now: float) -> np.ndarray:
        """Field readings of the kept vehicles; NaN (so the vehicle leaves the sums) for a
        vehicle reading older than STALE_AFTER, or a position outside a grid field's extent."""
        if self.config.vehicle_sensor:
            seen = np.array([self.link.states[int(i)].seen_field for i in snap.ids[keep]])
            values = snap.values[keep].copy()
            values[~(now - seen < STALE_AFTER)] = np.nan
            return values
        positions, field = snap.positions[keep], self.sensor.field
        if field.extent is None or getattr(field, "fill", None) is not None:
            return self.sensor.read(positions)
        inside = field.contains(positions)
        values = np.full(len(positions), np.nan)
        values[inside] = self.sensor.read(positions[inside])
        for sysid, ok in zip(snap.ids[keep].tolist(), inside.tolist(), strict=True):
            v = self._vehicle(sysid)
            if not ok and not v.outside:
                self._note(EventKind.OUTSIDE, "warn", f"vehicle {sysid} is outside the field's "
                           f"extent {list(field.extent)}: out of the sums until it is back",
                           sysid)
            v.outside = not ok
        return values

    def _seek(self) -> str:
        """The control loop, one tick every 1/rate_hz of vehicle time until the centroid held
        within epsilon for `hold` s or the duration is reached; returns which."""
        cfg = self.config
        period = 1.0 / cfg.rate_hz
        if self.on_phase is not None:
            self.on_phase("seeking")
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
        self._progress(now)
        if self._t0 is None:
            self._start_clock(now)  # t = 0 is the first tick, as a replay's first burst
        t = now - self._t0
        snap, keep = self._controlled(now)
        values = self._readings(snap, keep, now)
        usable = np.isfinite(values)
        ids = snap.ids[keep][usable]
        frame, events = self.controller.tick(
            t, time.monotonic() - self._wall0, ids, snap.positions[keep][usable],
            snap.headings[keep][usable], snap.altitudes[keep][usable], values[usable],
        )
        if len(ids):
            self.turns.send(ids, frame.omega, speeds=snap.speeds[keep][usable], t=now)
        newest = max((self.link.states[int(i)].wall_position for i in ids), default=math.nan)
        self.tick_stats.append(TickStat(t, wall_tick, newest, time.monotonic(), len(ids)))
        self.ticks += 1
        self.last_frame = frame
        if self._first_distance is None and math.isfinite(frame.distance_to_source):
            self._first_distance = frame.distance_to_source
        self._emit([e.at(e.t_vehicle + self._t0) for e in events])
        if self.recorder is not None:
            self.recorder.log_frame(frame)
            if self.recorder.links_due(t):
                states = [self.link.states[i] for i in self.link.ids(alive_only=False)]
                self.recorder.log_links(link_frame(states, t))
        return t

    def _end(self) -> None:
        mode = self.config.end_mode
        handles = [self.action.set_mode(i, mode, wait=False) for i in self.link.ids()]
        self.link.wait(handles, raise_errors=False)
        self.poll(0.0)
        self._note(EventKind.END, "info", f"mission over: vehicles to {mode}")

    def _summary(self, reason: str) -> Summary:
        cfg, frame, ctl = self.config, self.last_frame, self.controller
        bound = None
        if self._first_distance is not None:
            bound = max(self._first_distance - cfg.epsilon, 0.0) / cfg.speed
        # Arrived: within epsilon for `hold` seconds, or (hold = 0) within epsilon at all.
        converged = ctl.holding_done if cfg.hold > 0 else ctl.arrived_at is not None
        return Summary(
            mission=cfg.name, converged=converged, time_to_source=ctl.arrived_at,
            final_distance=frame.distance_to_source if frame is not None else math.nan,
            duration=frame.t_vehicle if frame is not None else 0.0, reason=reason,
            vehicles=self.link.ids(alive_only=False), ticks=self.ticks,
            lost={i: v.losses for i, v in sorted(self.vehicles.items()) if v.losses},
            rejected=self._rejected, straight_line_bound=bound,
        )
