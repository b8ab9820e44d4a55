"""The mission sequence: connect, take off if needed, GUIDED, altitude layers, seek, end.

The station wires the link (MAVLink), the sensor model, the controller (the paper's law) and the
recorder. It runs on the vehicles' clock: the control rate, hold times and the mission duration
are seconds of vehicle time, so a fake at --speedup 20 and SITL at --speedup 1 fly the same
mission. A fault in one vehicle (lost link, rejected command) never stops the others.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.core.controller import ControllerConfig, SwarmController
from fleet.core.fields import Sensor
from fleet.errors import CommandRejected, LinkError
from fleet.link.geo import GRAVITY
from fleet.link.link import Link
from fleet.link.state import link_frame
from fleet.mission.spec import Mission
from fleet.records import Event, LinkFrame

log = logging.getLogger(__name__)

STALE_AFTER = 1.0  # s of vehicle time: older positions leave the sums
RETRY_AFTER = 2.0  # s of vehicle time between attempts at a rejected mode change
LINK_LOG_PERIOD = 0.5  # s of vehicle time between link-state records
TAKEOFF_MIN = 10.0  # m above home: under this a vehicle counts as on the ground
CLIMB_WINDOW = 2.0  # s of vehicle time over which a finished climb holds its altitude
TAKEOFF_DEADLINE = 180.0  # s of vehicle time for the whole take-off


@dataclass(frozen=True)
class TickStat:
    """Timing of one control tick, for benchmarks. Wall times are time.monotonic() seconds.

    t: vehicle seconds since seeking began. wall_tick: the tick started (telemetry snapshot).
    wall_newest: the newest position used arrived. wall_sent: the last turn command was sent.
    vehicles: how many vehicles were commanded.
    """

    t: float
    wall_tick: float
    wall_newest: float
    wall_sent: float
    vehicles: int


@dataclass
class Summary:
    """What a run achieved. Times are seconds of vehicle time since seeking began."""

    mission: str
    converged: bool
    time_to_source: float | None
    final_distance: float
    duration: float
    reason: str
    vehicles: list[int]
    ticks: int
    lost: dict[int, int] = field(default_factory=dict)
    rejected: int = 0
    straight_line_bound: float | None = None

    def lines(self) -> list[str]:
        """The summary as the few lines `fleet run` prints."""
        state = "converged" if self.converged else "did not converge"
        out = [f"{self.mission}: {state} ({self.reason}) after {self.duration:.1f} s of "
               f"vehicle time, {len(self.vehicles)} vehicles {self.vehicles}"]
        if self.time_to_source is not None:
            bound = ""
            if self.straight_line_bound:
                bound = (f" (straight-line bound {self.straight_line_bound:.1f} s, ratio "
                         f"{self.time_to_source / self.straight_line_bound:.2f})")
            out.append(f"time to source: {self.time_to_source:.1f} s{bound}")
        if math.isfinite(self.final_distance):
            out.append(f"final distance of the centroid to the source: {self.final_distance:.1f} m")
        if self.lost:
            out.append("links lost: " + ", ".join(f"v{k} x{v}" for k, v in self.lost.items()))
        if self.rejected:
            out.append(f"rejected commands: {self.rejected}")
        return out

    def as_dict(self) -> dict:
        return {k: v for k, v in self.__dict__.items()}


class Station:
    """Flies `mission` over `link`, logging to `recorder` (a fleet.recording.Recorder or None).

    Args:
        mission: the validated mission.
        link: an open Link to the vehicles.
        recorder: receives frames, link states and events.
        expected: how many vehicles to wait for (the rest may join later).
        on_event: called with every Event (times relative to the first control tick, NaN
            before it), e.g. to print them.
        watchdog: returns None while the vehicles' simulator runs, else why it stopped (the
            fakes' process); checked while waiting and at every tick.
    """

    def __init__(self, mission: Mission, link: Link, recorder=None, expected: int | None = None,
                 on_event=None, watchdog=None):
        self.mission = mission
        self.on_event = on_event
        self.watchdog = watchdog
        self.link = link
        self.recorder = recorder
        self.expected = expected or mission.swarm.count
        self.field = mission.build_field()
        self.sensor = Sensor(self.field, mission.sensor.noise_std, mission.sensor.seed)
        c, v = mission.control, mission.vehicles
        max_rate = c.max_turn_rate
        if c.profile == "ardupilot":
            max_rate = min(max_rate, GRAVITY * math.tan(math.radians(v.roll_limit_deg)) / c.speed)
        source = self.field.source
        self.controller = SwarmController(
            ControllerConfig(
                k_gamma=c.k_gamma, max_rate=max_rate, degenerate_below=c.degenerate_below,
                source=None if source is None else (float(source[0]), float(source[1])),
                epsilon=mission.run.epsilon, hold=mission.run.hold,
            ),
            self.field,
        )
        self.layers: dict[int, float] = {}
        self._pending: dict[int, object] = {}
        self._retry_at: dict[int, float] = {}
        self._lost: dict[int, int] = {}
        self._rejected = 0
        self._t0: float | None = None  # link-clock time of the first tick (t = 0)
        self._early: list[Event] = []  # events before t = 0, for the recorder
        self._released: set[int] = set()  # left GUIDED on their own: not taken back
        self._outside: set[int] = set()  # outside a grid field's extent
        self._guided: set[int] = set()  # seen in GUIDED since the station engaged them
        self._wall0 = time.monotonic()
        self._next_link_log = 0.0
        self.ticks = 0
        self.tick_stats: list[TickStat] = []
        self.last_frame = None
        self._first_distance: float | None = None

    # ---- events ----------------------------------------------------------------------------

    def _emit(self, events: list[Event]) -> None:
        """Count, print and record events stamped with the link's clock. t = 0 is the first
        control tick: before it events are printed without a time and recorded, once t = 0 is
        known, at negative times (as a replay of the tlog does)."""
        for e in events:
            if e.vehicle is not None:
                if e.text.startswith(f"vehicle {e.vehicle} lost"):
                    self._lost[e.vehicle] = self._lost.get(e.vehicle, 0) + 1
                elif e.text.startswith((f"vehicle {e.vehicle} back",
                                        f"vehicle {e.vehicle} joined")):
                    self._released.discard(e.vehicle)  # its link is back: fly it again
            if e.level == "error":
                self._rejected += 1
            seeking = self._t0 is not None
            if self.on_event is not None:
                t = e.t_vehicle - self._t0 if seeking else math.nan
                self.on_event(Event(t, e.level, e.text, e.vehicle))
            if self.recorder is not None:
                if seeking:
                    self.recorder.log_event(replace(e, t_vehicle=e.t_vehicle - self._t0))
                else:
                    self._early.append(e)

    def _check_watchdog(self) -> None:
        failure = self.watchdog() if self.watchdog is not None else None
        if failure:
            raise LinkError(failure)

    def _start_clock(self, now: float) -> None:
        """Make link-clock time `now` t = 0 and record the events that waited for it."""
        self._t0 = now
        if self.recorder is not None:
            for e in self._early:
                self.recorder.log_event(replace(e, t_vehicle=e.t_vehicle - now))
        self._early = []

    def _poll(self, timeout: float) -> None:
        self._emit(self.link.poll(timeout))

    # ---- the sequence ----------------------------------------------------------------------

    def run(self) -> Summary:
        """Fly the whole mission; returns the summary. Raises LinkError when fewer than three
        vehicles answer before the deadline."""
        v = self.mission.vehicles
        ids = self.link.wait_for_vehicles(self.expected, timeout=v.wait)
        self._emit(self.link.poll(0.0))
        self._check_watchdog()
        if len(ids) < 3:
            raise LinkError(
                f"only {len(ids)} of {self.expected} vehicles answered within {v.wait:g} s "
                f"(endpoints: {', '.join(ep.spec for ep in self.link.endpoints)}); "
                "at least 3 are needed"
            )
        if len(ids) < self.expected:
            self._emit([Event(self.link.clock.now(), "warn",
                              f"going on with {len(ids)} of {self.expected} vehicles {ids}")])
        for i, sysid in enumerate(sorted(set(ids) | set(range(1, self.expected + 1)))):
            self.layers[sysid] = v.altitude + i * v.altitude_step
        try:
            self._request_streams(ids)
            self._take_off(ids)
            for sysid in ids:
                self._engage(sysid)
            self._settle_commands()
            guided = [i for i in self.link.ids() if self.link.states[i].mode == "GUIDED"]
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
            self._emit([Event(self.link.clock.now(), "warn", what)])
            self._end()
            raise
        self._end()
        return self._summary(reason)

    def _stream_rates(self) -> dict[str, float]:
        # Positions (with the heading) at twice the control rate, so each tick has one at most
        # half a period old; ATTITUDE only for the bank, at the control rate.
        c = self.mission.control
        rate = max(2.0 * c.rate_hz, 10.0)
        rates = {"GLOBAL_POSITION_INT": rate, "ATTITUDE": max(c.rate_hz, 5.0), "VFR_HUD": 2.0,
                 "SYS_STATUS": 1.0}
        if self.mission.sensor.source == "vehicle":
            rates["NAMED_VALUE_FLOAT"] = rate
        return rates

    def _request_streams(self, ids: list[int]) -> None:
        handles = self.link.request_streams(self._stream_rates(), ids)
        self.link.wait(handles, raise_errors=False)
        for h in handles:
            if not h.ok:
                self._emit([Event(self.link.clock.now(), "warn",
                                  f"vehicle {h.sysid}: stream request {h.params[0]:.0f} not "
                                  f"accepted ({h.error}); using its default rates", h.sysid)])

    def _take_off(self, ids: list[int]) -> None:
        """Take off the vehicles on the ground as a plain ArduPlane does: TAKEOFF mode, arm,
        climb to TKOFF_ALT. Done when every one is above TAKEOFF_MIN and has stopped climbing
        (its altitude changed by under 1 m over CLIMB_WINDOW s), or after TAKEOFF_DEADLINE."""
        states = self.link.states
        grounded = [i for i in ids if not states[i].armed or states[i].altitude < TAKEOFF_MIN]
        if not grounded:
            return
        self._emit([Event(self.link.clock.now(), "info", f"taking off: vehicles {grounded}")])
        for step in (lambda s: self.link.set_mode(s, "TAKEOFF", wait=False),
                     lambda s: self.link.arm(s, wait=False)):
            self.link.wait([step(i) for i in grounded], raise_errors=False)
        history: dict[int, list[tuple[float, float]]] = {i: [] for i in grounded}
        deadline = self.link.clock.now() + TAKEOFF_DEADLINE
        while self.link.clock.now() < deadline:
            self._poll(0.05)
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
        self._emit([Event(self.link.clock.now(), "warn",
                          f"take-off not finished within {TAKEOFF_DEADLINE:g} s; going on")])

    def _engage(self, sysid: int) -> None:
        """Ask a vehicle for GUIDED (then its altitude layer) without blocking the others."""
        if sysid in self._pending or self.link.clock.now() < self._retry_at.get(sysid, 0.0):
            return
        self._pending[sysid] = ("mode", self.link.set_mode(sysid, "GUIDED", wait=False))

    def _progress_commands(self, now: float) -> None:
        for sysid, (kind, handle) in list(self._pending.items()):
            if not handle.done:
                continue
            del self._pending[sysid]
            if kind == "alt" and handle.result == mavlink.MAV_RESULT_UNSUPPORTED:
                # ArduPlane without the guided-slew commands: MAV_CMD_DO_CHANGE_ALTITUDE is
                # always there (COMMAND_INT, param1 altitude, param2 its frame).
                self._pending[sysid] = ("alt-fallback", self.link.send_command(
                    sysid, mavlink.MAV_CMD_DO_CHANGE_ALTITUDE,
                    (self.layers[sysid], mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT),
                    frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT))
                continue
            if not handle.ok:
                self._retry_at[sysid] = now + RETRY_AFTER
                self._emit([Event(now, "warn", f"vehicle {sysid}: will retry {handle.name} in "
                                               f"{RETRY_AFTER:g} s", sysid)])
            elif kind == "mode":
                v = self.mission.vehicles
                alt = self.layers.setdefault(sysid, v.altitude + len(self.layers) * v.altitude_step)
                self._pending[sysid] = ("alt", self.link.change_altitude(sysid, alt, wait=False))

    def _settle_commands(self) -> None:
        """Poll until the GUIDED and altitude commands sent so far are resolved (each command
        ends after its retries, so this is bounded)."""
        while self._pending:
            self._poll(0.02)
            self._progress_commands(self.link.clock.now())
            if all(kind == "mode" and self._retry_at.get(i, 0) > self.link.clock.now()
                   for i, (kind, _) in self._pending.items()):
                break
        # The heartbeat that shows the new mode follows the ACK; wait for it (bounded).
        deadline = self.link.clock.now() + 3.0
        while self.link.clock.now() < deadline and any(
            self.link.states[i].mode != "GUIDED" for i in self.link.ids()
            if i not in self._retry_at
        ):
            self._poll(0.02)

    def _controlled(self, now: float):
        """The live vehicles in GUIDED with fresh positions: the swarm of this tick."""
        snap = self.link.telemetry()
        modes = np.array([self.link.states[i].mode == "GUIDED" for i in snap.ids], dtype=bool)
        fresh = (snap.age < STALE_AFTER) & np.all(np.isfinite(snap.positions), axis=1)
        fresh &= np.isfinite(snap.headings)
        for sysid, ok in zip(snap.ids.tolist(), modes.tolist(), strict=True):
            if ok:
                self._guided.add(sysid)
                self._released.discard(sysid)
            elif sysid in self._guided and sysid not in self._pending:
                # A pilot or a failsafe took it out of GUIDED: respect that. It rejoins if it
                # is put back in GUIDED, or after its link was lost and came back.
                self._guided.discard(sysid)
                self._released.add(sysid)
                self._emit([Event(now, "warn", f"vehicle {sysid} left GUIDED (now "
                                  f"{self.link.states[sysid].mode}): out of the swarm", sysid)])
            elif sysid not in self._released:
                self._engage(sysid)  # joined late, came back, or a rejected GUIDED to retry
        return snap, modes & fresh & snap.alive

    def _readings(self, snap, keep: np.ndarray, now: float) -> np.ndarray:
        """Field readings of the kept vehicles; NaN (so the vehicle leaves the sums) for a
        vehicle reading older than STALE_AFTER, or a position outside a grid field's extent."""
        if self.mission.sensor.source == "vehicle":
            seen = np.array([self.link.states[int(i)].seen_field for i in snap.ids[keep]])
            values = snap.values[keep].copy()
            values[~(now - seen < STALE_AFTER)] = np.nan
            return values
        positions = snap.positions[keep]
        extent = self.field.extent
        if extent is None or getattr(self.field, "fill", None) is not None:
            return self.sensor.read(positions)
        inside = self.field.contains(positions)
        values = np.full(len(positions), np.nan)
        values[inside] = self.sensor.read(positions[inside])
        for sysid in snap.ids[keep][~inside].tolist():
            if sysid not in self._outside:
                self._outside.add(sysid)
                self._emit([Event(now, "warn", f"vehicle {sysid} is outside the field's extent "
                                  f"{list(extent)}: out of the sums until it is back", sysid)])
        self._outside &= set(snap.ids[keep][~inside].tolist())
        return values

    def _seek(self) -> str:
        c, run = self.mission.control, self.mission.run
        period = 1.0 / c.rate_hz
        next_tick = self.link.clock.now()
        while True:
            now = self.link.clock.now()
            if now < next_tick:
                self._poll(min(self.link.clock.wall_seconds(next_tick - now), 0.05))
                continue
            next_tick += period
            if next_tick < now:  # fell behind: skip, do not burst
                next_tick = now + period
            # Drain what arrived while we were busy, so the snapshot is the freshest there is.
            self._poll(0.0)
            self._check_watchdog()
            wall_tick = time.monotonic()
            self._progress_commands(now)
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
                # Bank for the turn rate needs the airspeed: VFR_HUD's, else the ground speed,
                # else the mission's cruise speed (before the first VFR_HUD arrives).
                speeds = snap.speeds[keep][usable]
                speeds = np.where(speeds > 0, speeds, c.speed)
                self.link.send_turn_rates(ids, frame.omega, c.profile, speeds=speeds, t=now)
            newest = max((self.link.states[int(i)].wall_position for i in ids), default=math.nan)
            self.tick_stats.append(TickStat(t, wall_tick, newest, time.monotonic(), len(ids)))
            self.ticks += 1
            self.last_frame = frame
            if self._first_distance is None and math.isfinite(frame.distance_to_source):
                self._first_distance = frame.distance_to_source
            self._emit([Event(e.t_vehicle + self._t0, e.level, e.text, e.vehicle)
                        for e in events])
            if self.recorder is not None:
                self.recorder.log_frame(frame)
                if t >= self._next_link_log:
                    self._next_link_log = t + LINK_LOG_PERIOD
                    self.recorder.log_links(self._link_frame(t))
            if self.controller.holding_done:
                return f"centroid within {run.epsilon:g} m for {run.hold:g} s"
            if t >= run.duration:
                return f"duration {run.duration:g} s reached"

    def _link_frame(self, t: float) -> LinkFrame:
        return link_frame([self.link.states[i] for i in self.link.ids(alive_only=False)], t)

    def _end(self) -> None:
        mode = "RTL" if self.mission.run.end == "rtl" else "LOITER"
        handles = [self.link.set_mode(i, mode, wait=False) for i in self.link.ids()]
        self.link.wait(handles, raise_errors=False)
        self._emit(self.link.poll(0.0))
        self._emit([Event(self.link.clock.now(), "info", f"mission over: vehicles to {mode}")])

    def _summary(self, reason: str) -> Summary:
        frame = self.last_frame
        distance = frame.distance_to_source if frame is not None else math.nan
        ctl = self.controller
        arrived = ctl.arrived_at
        bound = None
        first = self._first_distance
        if first is not None:
            bound = max(first - self.mission.run.epsilon, 0.0) / self.mission.control.speed
        # Arrived: within epsilon for `hold` seconds, or (hold = 0) within epsilon at all.
        converged = ctl.holding_done if self.mission.run.hold > 0 else arrived is not None
        return Summary(
            mission=self.mission.name, converged=converged, time_to_source=arrived,
            final_distance=distance,
            duration=frame.t_vehicle if frame is not None else 0.0, reason=reason,
            vehicles=self.link.ids(alive_only=False), ticks=self.ticks, lost=dict(self._lost),
            rejected=self._rejected, straight_line_bound=bound,
        )
