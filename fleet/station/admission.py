"""Admission: a vehicle's way into the swarm, step by step, each step retried until it holds.

With `[link] enforce_gcs`, three steps come first, as a ground station locks an ArduPilot to
itself: PARAMS reads which of the GCS parameters its firmware has (fleet.station.gcs_lock),
GCS_ID sets its GCS system id to the station's, then ENFORCE turns the enforcement on, after
which the aircraft carries out packets from the station only (each set done when the vehicle's
PARAM_VALUE reads the value; in this order, so the second comes from the GCS it names). An
aircraft with none of them is said so and admitted unlocked.

STREAMS asks for every telemetry stream the station reads (MAV_CMD_SET_MESSAGE_INTERVAL); a
stream the vehicle refuses is used at its default rate (said once), one never acknowledged is
asked for again. A vehicle on the ground (disarmed, or under TAKEOFF_MIN) takes off as a plain
ArduPlane does: TAKEOFF mode, arm, climb to TKOFF_ALT (done once it has stopped climbing above
TAKEOFF_MIN, or after TAKEOFF_DEADLINE). MODE asks for GUIDED, unless a pilot took the vehicle
out of it; LAYER gives its altitude layer (MAV_CMD_GUIDED_CHANGE_ALTITUDE, or its fallback).
Both are done on their ACK, or once the telemetry shows them done after the request (a
heartbeat in GUIDED, the altitude of the layer): a lossy radio may lose the ACK of a command
that arrived. Then the vehicle is REJOINING: `fleet.core.formation` lets it into the sums.

A refused or unacknowledged command is retried after `fleet.station.vehicle.backoff` seconds,
again and again while the vehicle is alive (a lost one starts over when it is heard again);
every retry is an event.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from fleet.link.actions import Action
from fleet.link.protocol import GCS_SYSID, PlaneMode
from fleet.link.state import VehicleState
from fleet.records import Event, EventKind
from fleet.station import gcs_lock
from fleet.station.config import StationConfig
from fleet.station.vehicle import Phase, Vehicle

TAKEOFF_MIN = 10.0  # m above home: under this a vehicle counts as on the ground
CLIMB_WINDOW = 2.0  # s of vehicle time over which a finished climb holds its altitude
TAKEOFF_DEADLINE = 180.0  # s of vehicle time a take-off may take
LAYER_TOLERANCE = 2.0  # m: a vehicle this close to its layer's altitude holds its layer


class Admission:
    """Drives vehicles through their admission steps over `action`'s commands.

    Args:
        action: the link's commands.  states: system id -> the link's VehicleState.
        config: the station's configuration (stream rates).
        emit: receives the events of the steps.
    """

    def __init__(self, action: Action, states: dict[int, VehicleState], config: StationConfig,
                 emit: Callable[[list[Event]], None]) -> None:
        self.action, self.states, self.config, self.emit = action, states, config, emit

    def begin(self, v: Vehicle, now: float, why: str) -> None:
        """Start vehicle `v`'s admission at vehicle time `now` (s); `why` says what caused it."""
        v.admissions += 1
        v.admitted_at = now
        v.guided = False
        v.rejoin_margin = math.nan  # it rejoins as any returning vehicle does
        v.retry_at = now
        v.enter(Phase.PARAMS if self.config.enforce_gcs else Phase.STREAMS)
        v.streams = list(self.config.stream_rates())
        first = ("locking it to this station" if self.config.enforce_gcs
                 else "asking for its streams")
        self._event(now, v, "info", f"vehicle {v.sysid} {why}: {first}")

    def progress(self, v: Vehicle, now: float) -> None:
        """Move `v` on if its step's commands are resolved, or send them when they are due."""
        if not v.admitting:
            return
        if (v.steps or v.attempts) and self._evident(v):
            self._next(v, now)  # the telemetry shows it done: the ACK was lost, not the command
        elif v.steps:
            if all(h.done for h in v.steps):
                self._resolved(v, now)
        elif v.phase is Phase.CLIMB:
            self._climbing(v, now)
        elif now >= v.retry_at:
            self._send(v)

    def _evident(self, v: Vehicle) -> bool:
        """Whether the telemetry shows `v`'s MODE or LAYER step done whatever its ACK: its
        heartbeat in GUIDED, or its altitude within LAYER_TOLERANCE of its layer."""
        s = self.states[v.sysid]
        if v.phase is Phase.MODE:
            return s.custom_mode == PlaneMode.GUIDED
        if v.phase is Phase.LAYER:
            return abs(s.altitude - v.layer) <= LAYER_TOLERANCE
        return False

    def _send(self, v: Vehicle) -> None:
        """The commands of `v`'s current step."""
        sysid, act = v.sysid, self.action
        if v.phase is Phase.PARAMS:
            v.steps = [act.read_param(sysid, name, wait=False) for name in gcs_lock.NAMES]
        elif v.phase in (Phase.GCS_ID, Phase.ENFORCE):
            name, value, kind = v.lock[0 if v.phase is Phase.GCS_ID else 1]
            v.steps = [act.set_param(sysid, name, value, wait=False, param_type=kind)]
        elif v.phase is Phase.STREAMS:
            rates = self.config.stream_rates()
            v.steps = act.request_streams({name: rates[name] for name in v.streams}, [sysid])
        elif v.phase is Phase.TAKEOFF:
            v.steps = [act.set_mode(sysid, PlaneMode.TAKEOFF, wait=False)]
        elif v.phase is Phase.ARM:
            v.steps = [act.arm(sysid, wait=False)]
        elif v.phase is Phase.MODE:
            v.steps = [act.set_mode(sysid, PlaneMode.GUIDED, wait=False)]
        elif v.phase is Phase.LAYER:
            v.steps = [act.change_altitude(sysid, v.layer, wait=False)]

    def _resolved(self, v: Vehicle, now: float) -> None:
        failed = [h for h in v.steps if not h.ok]
        if v.phase is Phase.PARAMS and len(failed) < len(v.steps):  # it answers: a firmware
            failed = []  # without some of them, not a lost request
        if v.phase is Phase.STREAMS:
            # request_streams gives one handle per message, in the order asked for
            for name, h in zip(list(v.streams), v.steps, strict=True):
                if h.ok or h.result is not None:
                    v.streams.remove(name)
                if not h.ok and h.result is not None:  # refused: its default rate it is
                    self._event(now, v, "warn", f"vehicle {v.sysid}: stream request for "
                                f"{name} not accepted ({h.error}); using its default rate")
            failed = [h for h in failed if h.result is None]  # unanswered: ask again
        if failed:
            wait = v.retry(now)
            self.emit([Event(now, EventKind.RETRY, "warn", f"vehicle {v.sysid}: will retry "
                             f"{failed[0].name} in {wait:g} s", v.sysid)])
            return
        self._next(v, now)

    def _next(self, v: Vehicle, now: float) -> None:
        """The step after `v`'s current one, started now."""
        s = self.states.get(v.sysid)
        if v.phase is Phase.PARAMS:
            self._plan(v, now)
        elif v.phase is Phase.GCS_ID:
            v.enter(Phase.ENFORCE)
        elif v.phase is Phase.ENFORCE:
            v.enter(Phase.STREAMS)
            (gcs, sysid, _), (enforce, value, _) = v.lock
            self._event(now, v, "info", f"vehicle {v.sysid} takes commands from this station "
                        f"only ({gcs} = {sysid:g}, {enforce} = {value:g})")
        elif v.phase is Phase.STREAMS and s is not None and (
                not s.armed or s.altitude < TAKEOFF_MIN):
            v.enter(Phase.TAKEOFF)
            self._event(now, v, "info", f"vehicle {v.sysid} is on the ground: taking off")
        elif v.phase is Phase.TAKEOFF:
            v.enter(Phase.ARM)
        elif v.phase is Phase.ARM:
            v.enter(Phase.CLIMB)
            v.climb, v.climb_since = [], now
        elif v.phase in (Phase.STREAMS, Phase.CLIMB) and v.pilot:
            v.enter(Phase.RELEASED)  # its mode is the pilot's
        elif v.phase in (Phase.STREAMS, Phase.CLIMB):
            v.enter(Phase.MODE)
        elif v.phase is Phase.MODE:
            v.enter(Phase.LAYER)
        elif v.phase is Phase.LAYER:
            v.enter(Phase.REJOINING)
            self._event(now, v, "info", f"vehicle {v.sysid} admitted after "
                        f"{now - v.admitted_at:.1f} s: joining the swarm")
        if v.admitting and v.phase is not Phase.CLIMB:
            self._send(v)

    def _plan(self, v: Vehicle, now: float) -> None:
        """After PARAMS: lock `v` with the parameters it has, or say why it cannot be."""
        found = {h.param: (h.value, h.param_type) for h in v.steps if h.ok}
        lock = gcs_lock.plan(found, GCS_SYSID)
        if isinstance(lock, str):
            v.enter(Phase.STREAMS)
            self._event(now, v, "warn", f"vehicle {v.sysid} cannot be locked to this station "
                        f"({lock}): admitting it unlocked")
        else:
            v.lock = lock
            v.enter(Phase.GCS_ID)

    def _climbing(self, v: Vehicle, now: float) -> None:
        """Done once above TAKEOFF_MIN with the altitude steady (within 1 m) over the last
        CLIMB_WINDOW s, or after TAKEOFF_DEADLINE."""
        altitude = self.states[v.sysid].altitude
        v.climb.append((now, altitude))
        while v.climb and v.climb[0][0] < now - CLIMB_WINDOW:
            v.climb.pop(0)
        alts = [a for _, a in v.climb]
        steady = now - v.climb[0][0] >= 0.9 * CLIMB_WINDOW and max(alts) - min(alts) <= 1.0
        if altitude >= TAKEOFF_MIN and steady:
            self._next(v, now)
        elif now - v.climb_since > TAKEOFF_DEADLINE:
            self._event(now, v, "warn", f"vehicle {v.sysid}: take-off not finished within "
                        f"{TAKEOFF_DEADLINE:g} s; going on")
            self._next(v, now)

    def _event(self, now: float, v: Vehicle, level: str, text: str) -> None:
        self.emit([Event(now, EventKind.ADMISSION, level, text, v.sysid)])
