"""The rigid-orbit lock: a swarm circling with a fixed, stretched formation, getting nowhere.

With every heading error gone (delta_i -> 0, paper Cor. A.2) the vehicles fly parallel paths:
the offsets x_i stop changing, whatever shape they had. A formation stretched far beyond the
field's scale (by a vehicle that came back from afar, say) estimates L_hat with an error of up
to M D (Prop. 2.3), enough to point it along a level curve instead of up the field: the swarm
then orbits the source far out, for ever. `LockWatch` notices it from what the station sees:

    over the last full turn of the guiding direction m_d (its angle swept 2 pi), no offset ever
    moved by more than RIGID of the spread D from where it was at the start of the turn, and the
    mean reading rose by less than STALLED of itself (or fell).

The rule that breaks it (`break_lock`), in two steps:

1. spread out: the vehicles farther from the centroid than the core (the MIN_CORE closest
   ones) plus the rejoin margin leave the sums and fly back in, as a returning vehicle does
   (fleet.core.formation); the compact core keeps seeking, and the others rejoin it once inside;
2. compact but still locked (nobody beyond the core plus the margin, more than MIN_CORE
   vehicles): the vehicle farthest from the centroid leaves the sums and may enter again only
   inside the core's own spread (a rejoin margin of 0), so the formation contracts by one
   vehicle's worth of stretch each time the lock is seen.

A swarm orbiting the peak itself is just as rigid and its readings do not rise either; for it
step 2 only draws the formation tighter around the peak (a tighter formation estimates L_hat
better, Prop. 2.3), once per full turn of m_d, and the vehicle flies straight back to the
centroid; the swarm stays where it is.
"""

from __future__ import annotations

import math

import numpy as np

from fleet.core import seeking

RIGID = 0.25  # offsets moving less than this fraction of D over the turn: a rigid formation
STALLED = 0.01  # the mean reading rising less than this fraction over the turn: no progress
MIN_CORE = 3


class LockWatch:
    """Follows the swarm tick by tick and says when it is locked in a rigid orbit."""

    def __init__(self) -> None:
        # (ids sorted, their offsets from the centroid (N, 2) m, mean reading) at the start
        self._start: tuple[np.ndarray, np.ndarray, float] | None = None
        self._angle = 0.0  # swept angle of m_d since the start of the window, radians
        self._last: float | None = None  # angle of m_d at the previous tick
        self._moved = 0.0  # the farthest any offset moved since the start of the window, m

    def reset(self) -> None:
        """Forget the window (after the lock was broken, or the swarm changed)."""
        self._start, self._angle, self._last, self._moved = None, 0.0, None, 0.0

    def update(self, ids: np.ndarray, positions: np.ndarray, m_d: np.ndarray,
               values: np.ndarray) -> bool:
        """One tick of the members: ids (N,), positions (N, 2) metres, the guiding direction
        m_d (2,) and their readings (N,). True when the last full turn of m_d was a lock."""
        if len(ids) < MIN_CORE or not np.all(np.isfinite(m_d)):
            self.reset()
            return False
        order = np.argsort(ids, kind="stable")
        members = np.asarray(ids)[order]
        offsets = (positions - seeking.centroid(positions))[order]
        mean = float(np.mean(values))
        angle = math.atan2(m_d[1], m_d[0])
        if self._start is None or not np.array_equal(members, self._start[0]):
            self.reset()
            self._start, self._last = (members, offsets, mean), angle
            return False
        _, before, mean0 = self._start
        shift = offsets - before
        self._moved = max(self._moved, float(np.max(np.hypot(shift[:, 0], shift[:, 1]))))
        self._angle += math.remainder(angle - self._last, 2 * math.pi)
        self._last = angle
        if abs(self._angle) < 2 * math.pi:
            return False
        spread = float(np.max(np.hypot(offsets[:, 0], offsets[:, 1])))
        locked = self._moved < RIGID * spread and mean - mean0 < STALLED * abs(mean0)
        self.reset()  # the next window starts here
        self._start, self._last = (members, offsets, mean), angle
        return locked


def core_members(positions: np.ndarray, margin: float) -> np.ndarray:
    """Which vehicles (N, 2) metres stay in the sums when a lock is broken: the MIN_CORE closest
    to the centroid and every vehicle within their spread plus `margin` metres of it. (N,)
    bool."""
    positions = np.asarray(positions, dtype=float)
    if len(positions) <= MIN_CORE:
        return np.ones(len(positions), dtype=bool)
    centre = seeking.centroid(positions)
    distance = np.linalg.norm(positions - centre, axis=1)
    core = np.sort(distance)[MIN_CORE - 1]
    return distance <= core + margin


def break_lock(positions: np.ndarray, margin: float) -> tuple[np.ndarray, float]:
    """The rule that breaks a lock of the vehicles at positions (N, 2) metres, `margin` the
    rejoin margin (2 u_r / k_gamma metres): (which stay in the sums (N,) bool, the margin the
    others rejoin with). Step 1 of the module's rule when anybody lies beyond the core plus
    `margin`, else step 2 (the farthest leaves, to rejoin with a margin of 0); nobody leaves a
    swarm of MIN_CORE or fewer."""
    keep = core_members(positions, margin)
    if keep.all() and len(keep) > MIN_CORE:
        distance = np.linalg.norm(positions - seeking.centroid(positions), axis=1)
        keep[int(np.argmax(distance))] = False
        return keep, 0.0
    return keep, margin
