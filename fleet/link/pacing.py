"""Which turn commands go out at a control tick: only those that say something new.

The control tick runs at the mission's rate over every aircraft, but a command costs radio
bytes: under a link budget (fleet.link.budget) an aircraft is sent a new SET_ATTITUDE_TARGET when

- it has none yet (or may have lost it), or its rejoining mark changed
  (fleet.link.turns.REJOINING_MARK): at once;
- the value it would be sent (the bank, or the yaw rate of the "rate" profile) moved `step` or
  more from the one it flies, and its command budget allows one: each aircraft earns a command
  every `spacing` seconds of vehicle time, and may spend one early by up to `slack` s (one tick),
  so over time it is sent at most one command per `spacing` (the generic cell rate algorithm);
- or `refresh` seconds passed since the last, whatever it says: ArduPlane drops a forced
  attitude 3 s after the last SET_ATTITUDE_TARGET, so the held command is repeated well inside.

Without a budget (step 0, spacing 0) every aircraft is sent every tick. The pacing also keeps
the turn rate each aircraft was last commanded (decoded from what went on the wire), which the
prediction between reports flies (fleet.core.predict). No I/O: the station and a replay's
recompute run the same rules.
"""

from __future__ import annotations

import math

import numpy as np

from fleet.link.network import MAX_FLEET_ID

REFRESH = 1.0  # s of vehicle time: a held command is repeated this often (ArduPlane holds 3 s)
BANK_STEP = math.radians(1.5)  # a bank change worth a command under a budget


class TurnPacing:
    """The last command each aircraft (by fleet id) was sent, and whether the next is due.

    Args:
        step: the change of the sent value (rad, or rad/s) worth a new command; 0 sends always.
        spacing: s of vehicle time per command each aircraft's budget earns (0: no limit).
        slack: s a command may come early against `spacing` (one control tick).
        refresh: s after which a command is repeated even if unchanged.
    """

    def __init__(self, step: float = 0.0, spacing: float = 0.0, slack: float = 0.0,
                 refresh: float = REFRESH) -> None:
        self.step, self.spacing, self.slack, self.refresh = step, spacing, slack, refresh
        self._value = np.full(MAX_FLEET_ID, np.nan)  # the value last sent
        self._mark = np.zeros(MAX_FLEET_ID)  # its rejoining mark
        self._sent = np.full(MAX_FLEET_ID, -np.inf)  # when (s, vehicle time)
        self._due = np.full(MAX_FLEET_ID, -np.inf)  # when the budget's next command is earned
        self.omega = np.zeros(MAX_FLEET_ID)  # CCW rad/s of the last command (0: none yet)
        self.sent_count = 0

    def due(self, ids: np.ndarray, values: np.ndarray, marks: np.ndarray, t: float
            ) -> np.ndarray:
        """(N,) bool: which of the aircraft `ids` (N,) are to be sent `values` (N,) with
        rejoining `marks` (N,) at vehicle time `t` (s)."""
        ids = np.asarray(ids, dtype=np.intp)
        last = self._value[ids]
        changed = ~(np.abs(values - last) < self.step)
        earned = t >= self._due[ids] - self.slack - 1e-9  # ticks fall on its edge
        return (np.isnan(last) | (marks != self._mark[ids]) | (changed & earned)
                | (t - self._sent[ids] >= self.refresh))

    def sent(self, ids: np.ndarray, values: np.ndarray, marks: np.ndarray, omega: np.ndarray,
             t: float) -> None:
        """Record that `ids` were sent `values` with `marks` at `t`, commanding `omega`."""
        ids = np.asarray(ids, dtype=np.intp)
        self._value[ids] = values
        self._mark[ids] = marks
        self._sent[ids] = t
        self._due[ids] = np.maximum(self._due[ids], t) + self.spacing
        self.omega[ids] = omega
        self.sent_count += len(ids)

    def forget(self, ids) -> None:
        """Aircraft that may have lost their command (lost, back, rebooted, joined): the next
        one goes at once. Until then they are predicted flying what they were last sent (a
        replay of the tlog knows no more)."""
        ids = np.asarray(list(ids), dtype=np.intp)
        self._value[ids] = np.nan
        self._sent[ids] = -np.inf
