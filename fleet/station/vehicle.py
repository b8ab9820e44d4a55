"""One aircraft's progress through the mission, as one small state machine.

    JOINED --streams--> STREAMS --GUIDED--> MODE --accepted--> LAYER --done--> SEEKING
       any --link lost--> LOST --heard again--> JOINED
       MODE, LAYER, SEEKING --a pilot or failsafe leaves GUIDED--> RELEASED
       RELEASED --its link lost and back--> JOINED

A refused step (its command rejected or never acknowledged) is tried again RETRY_AFTER seconds
later. Whether a vehicle is in the sums of a tick is the station's decision (alive, in GUIDED,
fresh readings); the phase says how far its set-up has come.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from fleet.link.commands import CommandHandle
from fleet.records import Event, EventKind

RETRY_AFTER = 2.0  # s of vehicle time between attempts at a refused step


class Phase(enum.Enum):
    """How far a vehicle's set-up has come."""

    JOINED = "joined"  # heard; nothing asked of it yet
    STREAMS = "streams"  # its telemetry streams asked for
    MODE = "mode"  # GUIDED asked for
    LAYER = "layer"  # in GUIDED; its altitude layer asked for
    SEEKING = "seeking"  # set up: it flies in the swarm
    RELEASED = "released"  # a pilot or a failsafe took it out of GUIDED: left alone
    LOST = "lost"  # its link is lost


@dataclass
class Vehicle:
    """The station's record of one aircraft.

    Attributes:
        sysid: its system id.  layer: metres above home of its altitude layer.
        phase: how far its set-up has come.  step: the command of the current step, in flight.
        retry_at: vehicle time (s) from which a refused step is tried again.
        refused: a step of it has been refused at least once.
        guided: seen in GUIDED since the station engaged it.
        outside: outside a grid field's extent (out of the sums, reported once).
        losses: how often its link was lost.
    """

    sysid: int
    layer: float
    phase: Phase = Phase.JOINED
    step: CommandHandle | None = None
    retry_at: float = -math.inf
    refused: bool = False
    guided: bool = False
    outside: bool = False
    losses: int = 0

    def may_engage(self, now: float) -> bool:
        """Whether GUIDED may be asked for at vehicle time `now`: nothing in flight, no retry
        pending, not released by a pilot."""
        return self.step is None and now >= self.retry_at and self.phase is not Phase.RELEASED

    def begin(self, phase: Phase, step: CommandHandle) -> None:
        """Enter `phase`, whose command `step` is in flight."""
        self.phase, self.step = phase, step

    def finish_step(self, now: float) -> Event | None:
        """The current step's command is resolved: a refused one is retried RETRY_AFTER
        seconds after `now` (the event says so); an accepted one leaves the step done."""
        step, self.step = self.step, None
        if step.ok:
            return None
        self.refused = True
        self.retry_at = now + RETRY_AFTER
        return Event(now, EventKind.RETRY, "warn", f"vehicle {self.sysid}: will retry "
                     f"{step.name} in {RETRY_AFTER:g} s", self.sysid)

    def in_guided(self) -> None:
        """Its heartbeat reports GUIDED: back in the swarm if a pilot had taken it out, or if it
        came back from a loss already in GUIDED."""
        self.guided = True
        if self.phase in (Phase.RELEASED, Phase.JOINED):
            self.phase = Phase.SEEKING

    def left_guided(self, now: float, mode: str) -> Event | None:
        """Its heartbeat reports `mode`, not GUIDED. After the station had it in GUIDED, and
        with no command of ours in flight, a pilot or a failsafe did this: respect it."""
        if not self.guided or self.step is not None:
            return None
        self.guided = False
        self.phase = Phase.RELEASED
        return Event(now, EventKind.RELEASED, "warn", f"vehicle {self.sysid} left GUIDED (now "
                     f"{mode}): out of the swarm", self.sysid)

    def lost(self) -> None:
        """Its link is lost."""
        self.losses += 1
        self.phase = Phase.LOST

    def heard(self) -> None:
        """It joined, or is heard again after a loss: it starts over (a pilot's release ends
        with the link that carried it)."""
        if self.phase in (Phase.LOST, Phase.RELEASED):
            self.phase = Phase.JOINED
