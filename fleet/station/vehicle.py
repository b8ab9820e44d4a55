"""One aircraft's progress through the mission, as one small state machine.

    JOINED ─admit─> STREAMS ─> [TAKEOFF ─> ARM ─> CLIMB] ─> MODE ─> LAYER ─> REJOINING ─> SEEKING
    any ─link lost─> LOST ─heard again─> admission
    LAYER, REJOINING, SEEKING ─a pilot or failsafe leaves GUIDED─> RELEASED ─back in GUIDED─>
        REJOINING

Admission (`fleet.station.admission`) takes a vehicle from STREAMS to REJOINING whenever it
appears, reappears after a loss, reboots, or stops sending positions while it is heard: its
telemetry streams, a take-off if it is on the ground, GUIDED (not for a vehicle a pilot took
out), its altitude layer. A refused or unacknowledged step is retried with a growing back-off
for as long as the vehicle is alive, and every retry is an event. REJOINING vehicles fly toward
the swarm and enter its sums once inside the formation (`fleet.station.formation`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from fleet.link.commands import CommandHandle

RETRY_FIRST = 2.0  # s of vehicle time before the first retry of a refused step
RETRY_GROWTH = 1.5  # each further retry waits this much longer ...
RETRY_MAX = 8.0  # ... up to this, s


class Phase(enum.Enum):
    """How far a vehicle's set-up has come."""

    JOINED = "joined"  # heard; nothing asked of it yet
    PARAMS = "params"  # [link] enforce_gcs: which GCS parameters it has (fleet.station.gcs_lock)
    GCS_ID = "gcs id"  # its GCS system id parameter set to the station's
    ENFORCE = "enforce"  # GCS sysid enforcement on: commands from the station only
    STREAMS = "streams"  # its telemetry streams asked for
    TAKEOFF = "takeoff"  # on the ground: TAKEOFF mode asked for
    ARM = "arm"  # in TAKEOFF: arming asked for
    CLIMB = "climb"  # climbing out to its take-off altitude
    MODE = "mode"  # GUIDED asked for
    LAYER = "layer"  # in GUIDED; its altitude layer asked for
    REJOINING = "rejoining"  # set up; flying back into the formation
    SEEKING = "seeking"  # in the swarm's sums
    RELEASED = "released"  # a pilot or a failsafe took it out of GUIDED: left alone
    LOST = "lost"  # its link is lost


ADMITTING = frozenset({Phase.PARAMS, Phase.GCS_ID, Phase.ENFORCE, Phase.STREAMS, Phase.TAKEOFF,
                       Phase.ARM,
                       Phase.CLIMB, Phase.MODE, Phase.LAYER})
_ADMITTING_VALUES = frozenset(p.value for p in ADMITTING)
FLYING = frozenset({Phase.LAYER, Phase.REJOINING, Phase.SEEKING})  # in GUIDED, ours


def backoff(attempt: int) -> float:
    """Seconds of vehicle time before retry number `attempt` (0 first) of a refused step."""
    return min(RETRY_FIRST * RETRY_GROWTH ** attempt, RETRY_MAX)


@dataclass
class Vehicle:
    """The station's record of one aircraft.

    Attributes:
        sysid: its system id.  layer: metres above home of its altitude layer.
        phase: how far its set-up has come.  steps: the commands of the current step, in flight.
        retry_at: vehicle time (s) from which a refused step is tried again; attempts: retries
            of the current step so far.  refused: a step of it has ever been refused.
        pilot: a pilot or a failsafe took it out of GUIDED (admission leaves its mode alone).
        guided: seen in GUIDED since its admission asked for it.
        outside: outside a grid field's extent (out of the sums, reported once).
        losses: how often its link was lost.  admissions: how often it was (re)admitted.
        admitted_at: vehicle time (s) its latest admission began.
        seeking_time: seconds of vehicle time it spent in the swarm's sums.
        rejoin_margin: metres beyond the members' spread it may enter the sums from while
            REJOINING; NaN: the configured formation margin (fleet.core.lock sets 0).
        streams: the messages whose stream is still to be asked for (STREAMS).
        lock: the two parameter sets that lock it to the station (GCS_ID, ENFORCE).
        climb: (time, altitude) samples of its take-off climb, the last CLIMB_WINDOW s;
            climb_since: vehicle time (s) the climb began.
    """

    sysid: int
    layer: float
    phase: Phase = Phase.JOINED
    steps: list[CommandHandle] = field(default_factory=list)
    retry_at: float = -math.inf
    attempts: int = 0
    refused: bool = False
    pilot: bool = False
    guided: bool = False
    outside: bool = False
    losses: int = 0
    admissions: int = 0
    admitted_at: float = math.nan
    seeking_time: float = 0.0
    rejoin_margin: float = math.nan
    streams: list[str] = field(default_factory=list)
    lock: tuple = ()
    climb: list[tuple[float, float]] = field(default_factory=list)
    climb_since: float = math.nan

    @property
    def admitting(self) -> bool:
        """Its admission is under way."""
        # By the phase's value: the station asks this of every vehicle every few ms, and an
        # enum member's hash is a Python call where a str's is cached.
        return self.phase._value_ in _ADMITTING_VALUES

    def enter(self, phase: Phase, steps: list[CommandHandle] = ()) -> None:
        """Move on to `phase`, whose commands `steps` are in flight (a fresh step)."""
        self.phase, self.steps, self.attempts = phase, list(steps), 0

    def retry(self, now: float) -> float:
        """The current step failed at vehicle time `now`: wait before it is tried again;
        returns the wait in seconds."""
        wait = backoff(self.attempts)
        self.attempts += 1
        self.refused = True
        self.steps = []
        self.retry_at = now + wait
        return wait

    def in_guided(self) -> None:
        """Its heartbeat reports GUIDED: a vehicle a pilot had taken out flies again, back
        into the formation."""
        self.guided = True
        if self.phase is Phase.RELEASED:
            self.pilot = False
            self.phase = Phase.REJOINING

    def release(self) -> None:
        """A pilot or a failsafe took it out of GUIDED: respect that."""
        self.guided = False
        self.pilot = True
        self.phase = Phase.RELEASED
        self.steps = []

    def lost(self) -> None:
        """Its link is lost: whatever was in flight is forgotten."""
        self.losses += 1
        self.phase = Phase.LOST
        self.steps = []

    def heard_again(self) -> None:
        """Heard after a loss: a pilot's release ends with the link that carried it."""
        self.pilot = False
