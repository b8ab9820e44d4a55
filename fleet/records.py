"""The records every layer hands on: control frames, link frames and typed events.

The station hands the recorder one ControlFrame per control tick, a LinkFrame every
LINK_PERIOD, and Events as they happen. The same records come out of a replayed tlog, so a live
run and its replay are logged by the same code and can be compared entity by entity. An event
carries a kind (EventKind): code decides on kinds, people read the text.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass, field

import numpy as np

LINK_PERIOD = 0.5  # s of vehicle time between link-state records (changes are logged at once)


@dataclass(frozen=True)
class ControlFrame:
    """The swarm and the control law at one tick, for the live vehicles only.

    Attributes:
        t_vehicle: seconds of vehicle (simulation) time since the mission started.
        t_wall: seconds of wall-clock time since the mission started.
        ids: (N,) int system ids of the vehicles in this frame.
        positions: (N, 2) metres ENU around the mission origin.
        headings: (N,) radians, the paper's angle alpha (counter-clockwise from East).
        altitudes: (N,) metres above the origin.
        values: (N,) field readings sigma(r_i) used by the controller.
        centroid: (2,) metres ENU.
        l_hat: (2,) ascending direction L_hat (paper eq. 4), field units per metre.
        m_d: (2,) unit guiding direction actually flown (the previous one when L_hat ~ 0).
        m_d_valid: False when |L_hat| was too small and m_d is the held previous direction.
        delta: (N,) radians, heading error in (-pi, pi].
        omega: (N,) rad/s counter-clockwise turn rate commanded (after saturation).
        sigma_centroid: field value at the centroid (model), NaN when unknown.
        distance_to_source: metres from centroid to the known source, NaN when unknown.
        degeneracy: smallest singular value of X over sqrt(N)*D; 0 means collinear.
        feed_forward: rad/s added to every omega (fleet.core.feedforward; 0 without).
        searching: m_d is a leg of the faint-plume search (fleet.core.search), not L_hat's.
        own_m_d: (N, 2) under consensus (fleet.core.onboard), each vehicle's own m_d^i, which
            its delta and omega are taken against (m_d is then the central one, for
            comparison); None for the central law.
        comms_edges: (E, 2) under consensus, indices into ids of the pairs that hear each
            other; None for the central law.
        comms_parts: under consensus, the connected parts of the comms graph (0: central).
        worst_angle: rad, under consensus the largest angle of any m_d^i to the central m_d.
        wind: (2,) m/s ENU, the swarm's wind estimate (fleet.core.wind; NaN before one);
            wind_spread: m/s, of the aircraft's own winds about it.
    """

    t_vehicle: float
    t_wall: float
    ids: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    altitudes: np.ndarray
    values: np.ndarray
    centroid: np.ndarray
    l_hat: np.ndarray
    m_d: np.ndarray
    m_d_valid: bool
    delta: np.ndarray
    omega: np.ndarray
    sigma_centroid: float = float("nan")
    distance_to_source: float = float("nan")
    degeneracy: float = float("nan")
    feed_forward: float = 0.0
    searching: bool = False
    own_m_d: np.ndarray | None = None
    comms_edges: np.ndarray | None = None
    comms_parts: int = 0
    worst_angle: float = float("nan")
    wind: np.ndarray | None = None
    wind_spread: float = float("nan")


@dataclass(frozen=True)
class LinkFrame:
    """Link state of every known vehicle at one instant.

    Attributes:
        t_vehicle: seconds of vehicle time since the mission started.
        ids: (K,) int system ids of every vehicle ever seen.
        alive: (K,) bool, heartbeat seen within the last 3 s of vehicle time.
        modes: K Plane mode names ("GUIDED", "LOITER", ...), "" when unknown.
        armed: (K,) bool.
    """

    t_vehicle: float
    ids: np.ndarray
    alive: np.ndarray
    modes: tuple[str, ...] = field(default_factory=tuple)
    armed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))


class EventKind(enum.Enum):
    """What an event is about, for code to decide on (the text is for people)."""

    JOINED = "joined"  # a vehicle's first heartbeat
    REFUSED = "refused"  # an aircraft the admission policy keeps out (fleet.link.admit)
    LOST = "lost"  # no heartbeat for the loss timeout
    BACK = "back"  # heard again after a loss
    REBOOTED = "rebooted"  # its time_boot_ms restarted: the autopilot reset
    ADMISSION = "admission"  # a step of a vehicle's (re)admission to the swarm
    MODE = "mode"  # its heartbeat reports another flight mode
    ARMING = "arming"  # armed or disarmed
    FAILSAFE = "failsafe"  # its heartbeat reports a MAV_STATE of trouble (CRITICAL ...), or not
    STATUSTEXT = "statustext"  # the vehicle's own message
    BAD_DATA = "bad data"  # telemetry breaking fleet.link.sanity's rules, dropped
    FOREIGN = "foreign"  # a vehicle's system id from another address (fleet.link.pinning)
    ACCEPTED = "accepted"  # a command acknowledged with ACCEPTED
    REJECTED = "rejected"  # a command refused (DENIED, FAILED, ...) or never acknowledged
    FALLBACK = "fallback"  # a command the vehicle does not support, replaced by another
    RETRY = "retry"  # a refused step will be tried again
    RELEASED = "released"  # a pilot or failsafe took the vehicle out of the swarm
    OUTSIDE = "outside"  # outside the field's extent: out of the sums
    ENDPOINT = "endpoint"  # an endpoint closed by its peer
    SWARM = "swarm"  # too few vehicles to seek, or enough again
    HELD = "held"  # |L_hat| ~ 0: the last guiding direction is kept
    SEARCH = "search"  # no gradient above the noise: a search began, or the gradient is found
    COMMS = "comms"  # under consensus, the comms graph split into parts, or joined again
    DEGENERATE = "degenerate"  # the geometry became nearly degenerate, or not any more
    LOCK = "lock"  # a rigid orbit far from the source, broken
    ARRIVAL = "arrival"  # the centroid reached the source
    SETUP = "setup"  # a step of the mission sequence (take-off, streams, going on with fewer)
    END = "end"  # the mission is over
    STOPPED = "stopped"  # the run was interrupted or failed


@dataclass(frozen=True)
class Event:
    """A notable happening for the text log: a vehicle lost or joined, a mode change, an error.

    Attributes:
        t_vehicle: seconds of vehicle time since the mission started.
        kind: what it is about (EventKind).
        level: "info", "warn" or "error".
        text: one line naming the vehicle and what happened.
        vehicle: system id the event concerns, or None for the swarm.
    """

    t_vehicle: float
    kind: EventKind
    level: str
    text: str
    vehicle: int | None = None

    def at(self, t_vehicle: float) -> Event:
        """The same event stamped `t_vehicle` seconds."""
        return dataclasses.replace(self, t_vehicle=t_vehicle)


LIST_ALL_BELOW = 13  # vehicles named one by one up to this many; more are named as ranges


def vehicle_list(ids) -> str:
    """Fleet ids as people read them: "v1, v2, v5" for a few, runs of consecutive ids as ranges
    for many ("v1-v250, v252-v1000"), so a line about a thousand aircraft stays one line."""
    ids = sorted(int(i) for i in ids)
    if len(ids) < LIST_ALL_BELOW:
        return ", ".join(f"v{i}" for i in ids)
    runs, start = [], None
    for k, i in enumerate(ids):
        if start is None:
            start = i
        if k + 1 == len(ids) or ids[k + 1] != i + 1:
            runs.append(f"v{start}" if start == i else f"v{start}-v{i}")
            start = None
    return ", ".join(runs)
