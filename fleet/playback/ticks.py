"""The ticks of a log with tick records (fleet.link.ticklog), for the Replayer.

Each record opens a tick (another network's record of the same tick joins it); the commands
that follow it are those the station's pacing found due. At the tick's close its vehicles are
carried from their last reports to the tick's stamp, exactly as the station carried them
(fleet.core.predict), in the wind estimate the record names, with the turn rates their recorded
commands asked for, and steered by the same angles (fleet.core.steering); then this tick's
commands update those rates. The frame's "recorded" commands are those in effect (sent now or
held from before); a recompute runs the controller on the same carried states and paces its
commands through its own fleet.link.pacing (the vehicles flying back turned toward its centroid,
as the station turns them), so with the same mission both agree.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fleet.core import formation, steering
from fleet.core.predict import PredictionError, carried
from fleet.link import ticklog
from fleet.link.network import MAX_FLEET_ID
from fleet.link.protocol import STALE_AFTER
from fleet.link.snapshot import best_speeds, telemetry
from fleet.link.state import VehicleState
from fleet.link.turns import commanded_omega, paced
from fleet.records import ControlFrame


def decode_turn_rates(msgs, speeds: np.ndarray) -> np.ndarray:
    """The CCW turn rates omega (N,) rad/s that N SET_ATTITUDE_TARGET packets command, undoing
    the link's encoding (fleet.link.turns.commanded_omega) with `speeds` (N,) m/s, the
    airspeeds the station planned with (NaN where unknown)."""
    return commanded_omega([m.type_mask for m in msgs], [m.q[0] for m in msgs],
                           [m.q[1] for m in msgs], [m.body_yaw_rate for m in msgs], speeds)


class RecordedTicks:
    """The open tick of `replayer` (a fleet.playback.replayer.Replayer) and every fleet id's
    last commanded turn rate."""

    def __init__(self, replayer) -> None:
        self.replayer = replayer
        self._tick: ticklog.TickRecord | None = None
        self._stamp = 0  # its tlog stamp, microseconds
        self._commands: list = []  # (message, fleet id) sent in it
        self.omega = np.zeros(MAX_FLEET_ID)  # the turn rate each fleet id was last commanded
        self.prediction = PredictionError(horizon=STALE_AFTER)  # as the station scores them

    @property
    def open(self) -> bool:
        """A tick is open (its commands may follow)."""
        return self._tick is not None

    def record(self, record: ticklog.TickRecord, stamp: int) -> None:
        """A tick record at tlog time `stamp` (µs): it opens a tick, or joins the open one."""
        if self._tick is not None and record.t != self._tick.t:
            self.close()
        if self._tick is None:
            self._tick, self._stamp = record, stamp
            return
        t = self._tick
        self._tick = replace(t, members=np.union1d(t.members, record.members),
                             back=np.union1d(t.back, record.back))

    def command(self, msg, target: int) -> None:
        """A turn command sent to fleet id `target` in the open tick."""
        self._commands.append((msg, target))

    def _flown(self, fleet_ids) -> list[VehicleState]:
        return [s for i in np.sort(fleet_ids).tolist()
                if (s := self.replayer.states.get(i)) is not None and np.isfinite(s.position[0])]

    def close(self) -> None:
        """The station's tick: its vehicles carried to the tick as it carried them, the commands
        it sent then, and (recomputing) what the controller and pacing give on the same."""
        rp = self.replayer
        record, stamp, commands = self._tick, self._stamp, self._commands
        self._tick, self._commands = None, []
        now, wall = rp.tick_clock(record.t)
        members, back = self._flown(record.members), self._flown(record.back)
        if not members and not back:
            return
        reported = telemetry(members + back, now)
        wind = np.nan_to_num(record.wind)  # the station's estimate, as it flew the tick in it
        _, errors, _ = self.prediction.update(reported.ids, reported.reported, reported.positions,
                                              reported.velocities, reported.headings,
                                              self.omega[reported.ids], wind)
        positions, headings, velocities = carried(
            reported.positions, reported.velocities, reported.headings,
            self.omega[reported.ids], reported.stamps, stamp, record.rate, STALE_AFTER, wind)
        snap = replace(reported, positions=positions, headings=headings, velocities=velocities)
        if commands:  # what they fly from now on
            targets = np.array([target for _, target in commands], dtype=int)
            speeds = best_speeds([rp.states.get(int(i)) or VehicleState(int(i))
                                  for i in targets])
            self.omega[targets] = decode_turn_rates([m for m, _ in commands], speeds)
        n = len(members)
        if not n:
            return
        rp.summary.ticks += 1
        part = slice(0, n)
        frame = ControlFrame(
            t_vehicle=record.t, t_wall=wall, ids=snap.ids[part],
            positions=snap.positions[part], headings=snap.headings[part],
            altitudes=snap.altitudes[part], values=snap.values[part],
            centroid=snap.positions[part].mean(axis=0), l_hat=np.full(2, np.nan),
            m_d=np.full(2, np.nan), m_d_valid=False, delta=np.full(n, np.nan),
            omega=self.omega[snap.ids[part]])
        if rp.recompute is not None:
            frame = self._recompute(frame, snap, n, record.now, record.wind)
        frame = replace(frame, wind=record.wind, wind_spread=record.wind_spread)
        rp.recorder.log_frame(frame)
        rp.recorder.log_prediction(record.t, errors)
        rp.recorder.log_commanded(record.t, snap.ids[part], self.omega[snap.ids[part]],
                                  label="recorded")
        rp.tick_links(now)

    def _recompute(self, frame: ControlFrame, snap, n: int, now: float, wind: np.ndarray
                   ) -> ControlFrame:
        """The controller's frame on the tick's carried states; logs the commands in effect
        that its pacing gives (the vehicles flying back turned toward its centroid, as the
        station turns them), steered in the station's `wind` (2,) m/s (NaN: none yet)."""
        rc, recorder = self.replayer.recompute, self.replayer.recorder
        sensor = rc.sensor
        values = frame.values if sensor is None else sensor.read(frame.positions,
                                                                  frame.altitudes)
        usable = np.isfinite(values)
        ids = frame.ids[usable]
        steer = rc.controller.config.steer  # the angles the station steered by
        ground = steering.made_good(snap.headings, snap.speeds, wind, snap.velocities)
        steered = steering.steered_angles(snap.headings, ground, steer)
        new, events = rc.controller.tick(
            frame.t_vehicle, frame.t_wall, ids, frame.positions[usable], steered[:n][usable],
            frame.altitudes[usable], values[usable], wind)
        for e in events:
            recorder.log_event(e)
        if rc.turns is None or rc.pacing is None:
            recorder.log_commanded(frame.t_vehicle, ids, new.omega, label="recomputed")
            return new
        back = slice(n, len(snap.ids))
        toward = np.zeros(len(snap.ids) - n)
        if len(toward) and np.all(np.isfinite(new.centroid)):
            cfg = rc.controller.config
            toward = formation.toward(snap.positions[back], steered[back], new.centroid,
                                      cfg.k_gamma, cfg.max_rate)
        flying = np.concatenate([ids, snap.ids[back]])
        rows = np.concatenate([np.flatnonzero(usable), np.arange(n, len(snap.ids))])
        speeds = snap.speeds[rows]
        omega = steering.heading_rates(np.concatenate([new.omega, toward]), snap.headings[rows],
                                       ground[rows], speeds, steer)
        rejoining = np.arange(len(flying)) >= len(ids)
        paced(rc.turns, rc.pacing, flying, omega, speeds, rejoining, now)
        recorder.log_commanded(frame.t_vehicle, ids, rc.pacing.omega[ids], label="recomputed")
        return new

