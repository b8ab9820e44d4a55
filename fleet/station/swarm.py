"""One control tick of the swarm: who flies in the sums, who flies back, and their commands.

Every tick takes the link's telemetry snapshot and sorts the live vehicles by their lifecycle:
SEEKING vehicles in GUIDED with fresh positions and readings are the members, summed into L_hat
by the controller; REJOINING ones enter the sums once inside the formation
(`fleet.core.formation`) and meanwhile fly toward the members' centroid. On the way it notices a
pilot's (or failsafe's) switch out of GUIDED, a vehicle that stopped sending positions while it
is heard (its streams are gone: a reboot, or a lost request) and a vehicle first heard after the
start; the latter two go through admission again.

The tick works on current states: each aircraft's last report carried forward to the tick
(fleet.core.predict), turning as it was last commanded. It records itself in the tlogs
(fleet.link.ticklog) before its commands, which go only to the aircraft the pacing finds due
(fleet.link.pacing); and it measures how far each new report lands from the prediction made
from the one before (`prediction`).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from fleet.core import formation, steering
from fleet.core import wind as air
from fleet.core.consensus import reaches
from fleet.core.lock import LockWatch, break_lock
from fleet.core.predict import PredictionError, carried
from fleet.core.sensor import Sensor
from fleet.link.protocol import FAILSAFE, ON_GROUND, STALE_AFTER, PlaneMode, mavlink_state_name
from fleet.link.snapshot import Telemetry
from fleet.link.ticklog import TickLog
from fleet.link.turns import Turns
from fleet.records import ControlFrame, Event, EventKind
from fleet.station.vehicle import FLYING, Phase

WATCHED = frozenset({Phase.REJOINING, Phase.SEEKING, Phase.RELEASED})  # may go stale
_CODE = {p: i for i, p in enumerate(Phase)}  # phases as integers, for masks over the snapshot
_WATCHED = np.array([_CODE[p] for p in WATCHED])
_UNSETTLED = np.array([_CODE[Phase.JOINED], _CODE[Phase.RELEASED]])
_FAILSAFE = np.array(sorted(FAILSAFE))
# A vehicle heard for READMIT_AFTER s of vehicle time after its last position lost its streams
# (a reboot, a lost request): it goes through admission again. Measured against its own
# traffic, so neither a silence of the vehicle (that is a loss) nor a stall of the station (or
# of a simulator), which holds back all of its packets at once, re-admits it.
READMIT_AFTER = 2.0
# s of vehicle time after an admission began before another for the same silence (its streams
# may take a moment; a vehicle that never streams is not re-admitted at every tick)
READMIT_HOLD = 5.0


def unfit_reason(s) -> str | None:
    """Why a vehicle in GUIDED must not fly in the swarm (a VehicleState: disarmed, landed by
    its EXTENDED_SYS_STATE, or its heartbeat reports a failsafe's MAV_STATE), or None when it
    may."""
    if not s.armed:
        return "disarmed"
    if s.landed_state == ON_GROUND:
        return "landed"
    if s.system_status in FAILSAFE:
        return f"reports {mavlink_state_name(s.system_status)}"
    return None


class Swarm:
    """The tick of `station` (a fleet.station.station.Station): its vehicles, link and
    controller, the turn commands `turns`, the model `sensor`."""

    def __init__(self, station, turns: Turns, sensor: Sensor) -> None:
        self.station, self.turns, self.sensor = station, turns, sensor
        self.lock = LockWatch()
        self._last_t: float | None = None
        self.ticklog = TickLog(station.link)
        self.prediction = PredictionError(horizon=STALE_AFTER)
        self.errors: list[np.ndarray] = []  # m, each tick's new reports against the prediction
        self.tick_errors = np.zeros(0)  # the last tick's
        self.wind = air.WindEstimate()  # the swarm's, from the aircraft flown (fleet.core.wind)

    def _predict(self, snap: Telemetry, stamp_us: int, rate: float) -> Telemetry:
        """`snap` carried to the tick at tlog time `stamp_us` in the swarm's wind
        (fleet.core.predict)."""
        positions, headings, velocities = carried(
            snap.positions, snap.velocities, snap.headings, self.turns.pacing.omega[snap.ids],
            snap.stamps, stamp_us, rate, STALE_AFTER, self.wind.or_calm())
        return replace(snap, positions=positions, headings=headings, velocities=velocities)

    def _score(self, snap: Telemetry, flying: np.ndarray) -> None:
        """How far the new reports of the vehicles `flying` (indices into the reported `snap`)
        land from their predictions; a replay scores the same vehicles of each tick."""
        ids = snap.ids[flying]
        _, distance, _ = self.prediction.update(
            ids, snap.reported[flying], snap.positions[flying], snap.velocities[flying],
            snap.headings[flying], self.turns.pacing.omega[ids], self.wind.or_calm())
        self.tick_errors = distance
        if len(distance):
            self.errors.append(distance.astype(np.float32))

    def tick(self, now: float, t: float, wall: float) -> tuple[ControlFrame, list[Event], float]:
        """The control tick at link-clock time `now`, mission time `t` and wall time `wall`
        (s): sends the turn commands and returns the frame, the controller's events and the
        monotonic arrival time of the newest position used."""
        st = self.station
        stamp = time.time()  # the tick's tlog time: the reports' ages are measured to it
        rate = st.link.clock.rate
        reported = st.link.telemetry()
        snap = self._predict(reported, int(stamp * 1e6), rate)
        members, joining = self._sort(snap, now)
        back = self._rejoin(snap, members, joining)
        values = self._readings(snap, members, now)
        usable = np.isfinite(values)
        keep = np.flatnonzero(members)[usable]
        steer = st.controller.config.steer
        ground = steering.made_good(snap.headings, snap.speeds, self.wind.vector, snap.velocities)
        steered = steering.steered_angles(snap.headings, ground, steer)
        frame, events = st.controller.tick(
            t, wall, snap.ids[keep], snap.positions[keep], steered[keep],
            snap.altitudes[keep], values[usable], self.wind.vector)
        self._watch_lock(frame)
        ids = np.concatenate([snap.ids[keep], snap.ids[back]])
        flown = np.concatenate([keep, back])
        self._score(reported, flown)
        if len(ids):
            omega = np.concatenate([frame.omega, self._toward(snap, back, frame.centroid,
                                                              steered)])
            speeds = snap.speeds[flown]  # the turn's course rate as the heading rate flying it
            omega = steering.heading_rates(omega, snap.headings[flown], ground[flown], speeds,
                                           steer)
            rejoining = np.arange(len(ids)) >= len(keep)
            self.ticklog.write(stamp, t, now, rate, snap.ids[keep], snap.ids[back],
                               self.wind.vector, self.wind.spread)
            self.turns.send(ids, omega, speeds=speeds, t=now, rejoining=rejoining)
        # the wind this tick flew in (as its record says); the next flies in the updated one
        frame = replace(frame, wind=self.wind.vector.copy(), wind_spread=self.wind.spread)
        self.wind.update(t, air.aircraft_winds(
            reported.winds[flown], reported.wind_age[flown], reported.velocities[flown],
            reported.headings[flown], reported.airspeeds[flown], STALE_AFTER))
        period = 0.0 if self._last_t is None else t - self._last_t
        self._last_t = t
        for sysid in snap.ids[keep].tolist():
            st.vehicles[sysid].seeking_time += period
        newest = float(np.max(snap.walls[flown])) if len(flown) else math.nan
        return frame, events, newest

    def _sort(self, snap: Telemetry, now: float) -> tuple[np.ndarray, np.ndarray]:
        """(members, joining): masks over the snapshot of the SEEKING and REJOINING vehicles
        that fly this tick (alive, in GUIDED, fresh positions and headings). Only the vehicles
        whose lifecycle may change this tick are looked at one by one (`_sort_one`): a vehicle
        settled in GUIDED, fit, and not silent while watched, stays as it is."""
        st = self.station
        guided = snap.modes == PlaneMode.GUIDED
        fresh = (snap.age < STALE_AFTER) & np.all(np.isfinite(snap.positions), axis=1)
        fresh &= np.isfinite(snap.headings)
        vehicles = [st.vehicle(sysid) for sysid in snap.ids.tolist()]
        phases = np.array([_CODE[v.phase] for v in vehicles], dtype=int)
        settled = np.array([v.guided for v in vehicles], dtype=bool) & ~np.isin(phases, _UNSETTLED)
        fit = snap.armed & (snap.landed != ON_GROUND) & ~np.isin(snap.status, _FAILSAFE)
        silent = ~(snap.silence < READMIT_AFTER)  # NaN: no position yet
        changing = ~(settled & guided & fit) | (silent & np.isin(phases, _WATCHED))
        for i in np.flatnonzero(changing).tolist():
            self._sort_one(vehicles[i], bool(guided[i]), bool(silent[i]), now)
            phases[i] = _CODE[vehicles[i].phase]
        flying = guided & fresh & snap.alive
        return (flying & (phases == _CODE[Phase.SEEKING]),
                flying & (phases == _CODE[Phase.REJOINING]))

    def _sort_one(self, v, ok: bool, silent: bool, now: float) -> None:
        """One vehicle's lifecycle at this tick: admitted when first heard, re-admitted when
        silent, back in GUIDED, or released from the swarm."""
        st = self.station
        s = st.link.states[v.sysid]
        unfit = unfit_reason(s)
        if v.phase is Phase.JOINED:  # heard before it could be admitted: admit it now
            st.admission.begin(v, now, "joined")
        elif v.phase in WATCHED and silent and now - v.admitted_at >= READMIT_HOLD:
            st.admission.begin(v, now, "stopped sending positions")
        elif ok and unfit is None:
            v.in_guided()
        elif v.phase in FLYING and v.guided and not v.steps:
            v.release()
            why = unfit or f"left GUIDED (now {s.mode})"
            st.note(EventKind.RELEASED, "warn", f"vehicle {v.sysid} {why}: out of the swarm",
                    v.sysid)

    def _rejoin(self, snap: Telemetry, members: np.ndarray, joining: np.ndarray) -> np.ndarray:
        """Let the joining vehicles inside the formation into the sums (`members`, a mask,
        gains them); returns the indices of those still flying back. Under consensus one must
        also hear a member: in the sums out of everyone's range it would have no direction
        of its own, nor bring its reading to anyone's."""
        joining = np.flatnonzero(joining)
        if not len(joining):
            return joining
        st = self.station
        formed = members.sum() >= formation.MIN_MEMBERS  # a formation to join, not the start
        margins = np.array([st.vehicles[int(snap.ids[i])].rejoin_margin for i in joining])
        margins[np.isnan(margins)] = st.config.formation_margin
        inside = np.zeros(len(joining), dtype=bool)
        for margin in np.unique(margins).tolist():
            has = margins == margin
            inside[has] = formation.inside(snap.positions[members], snap.positions[joining[has]],
                                           margin)
        comms = st.controller.config.comms
        if formed and comms is not None:  # and, under consensus, once it hears the members
            inside &= reaches(snap.positions[members], snap.positions[joining], comms)
        for i in joining[inside].tolist():
            sysid = int(snap.ids[i])
            st.vehicles[sysid].phase = Phase.SEEKING
            st.vehicles[sysid].rejoin_margin = math.nan
            members[i] = True
            if formed:
                st.note(EventKind.ADMISSION, "info", f"vehicle {sysid} is inside the "
                        "formation: in the sums", sysid)
        return joining[~inside]

    def _watch_lock(self, frame: ControlFrame) -> None:
        """Break a rigid-orbit lock (fleet.core.lock.break_lock): the vehicles it sends out
        leave the sums from the next tick and fly back in, entering again with its margin."""
        if frame.searching:  # a search is no orbit: watch afresh once it ends
            self.lock.reset()
            return
        if not frame.m_d_valid or not self.lock.update(frame.ids, frame.positions, frame.m_d,
                                                        frame.values):
            return
        keep, margin = break_lock(frame.positions, self.station.config.formation_margin)
        out = frame.ids[~keep]
        if not len(out):
            return
        self.lock.reset()
        for sysid in out.tolist():
            self.station.vehicles[sysid].phase = Phase.REJOINING
            self.station.vehicles[sysid].rejoin_margin = margin
        where = "its core" if margin else "its core's own spread"
        self.station.note(EventKind.LOCK, "warn", "rigid orbit: the formation did not change "
                          "over a full turn of m_d and the readings did not rise; vehicles "
                          f"{out.tolist()} fly back into {where}")

    def _toward(self, snap: Telemetry, back: np.ndarray, centre: np.ndarray,
                steered: np.ndarray) -> np.ndarray:
        """Turn rates that fly the vehicles `back` toward the members' centroid `centre`, from
        the angles they are `steered` by (fleet.core.steering)."""
        if not len(back) or not np.all(np.isfinite(centre)):
            return np.zeros(len(back))
        cfg = self.station.controller.config
        return formation.toward(snap.positions[back], steered[back], centre, cfg.k_gamma,
                                cfg.max_rate)

    def _readings(self, snap: Telemetry, keep: np.ndarray, now: float) -> np.ndarray:
        """Field readings of the kept vehicles; NaN (so the vehicle leaves the sums) for a
        vehicle reading older than STALE_AFTER, or a position outside a grid field's extent."""
        st = self.station
        if st.config.vehicle_sensor:
            seen = snap.read_at[keep]
            values = snap.values[keep].copy()
            values[~(now - seen < STALE_AFTER)] = np.nan
            return values
        positions, field = snap.positions[keep], self.sensor.field
        if field.extent is None or getattr(field, "fill", None) is not None:
            return self.sensor.read(positions, snap.altitudes[keep])
        inside = field.contains(positions)
        values = np.full(len(positions), np.nan)
        values[inside] = self.sensor.read(positions[inside], snap.altitudes[keep][inside])
        for sysid, ok in zip(snap.ids[keep].tolist(), inside.tolist(), strict=True):
            v = st.vehicle(sysid)
            if not ok and not v.outside:
                st.note(EventKind.OUTSIDE, "warn", f"vehicle {sysid} is outside the field's "
                        f"extent {list(field.extent)}: out of the sums until it is back", sysid)
            v.outside = not ok
        return values
