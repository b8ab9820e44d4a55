"""Where each aircraft is now, from its last report: the constant-speed unicycle carried forward.

A lean link reports each aircraft's position a few times a second, while the control tick runs at
the mission's rate (20 Hz). Between reports the station flies the paper's own model forward: the
aircraft keeps its ground speed V and turns at the rate omega it was last commanded, so over dt
seconds its ground velocity turns by Delta = omega dt and it moves along the arc's chord,

    r(t + dt) = r(t) + V dt sinc(Delta / 2) (cos(c + Delta / 2), sin(c + Delta / 2)),
    alpha(t + dt) = alpha(t) + Delta,

with c its course over ground (the reported velocity's direction), alpha its heading and
sinc(x) = sin(x) / x (exact for any Delta, and the straight line dt V at Delta = 0). In still air
course and heading are the same angle. In a steady wind w (the swarm's estimate,
fleet.core.wind) it is the velocity through the air, v - w, that turns at omega: the arc above
is flown through the air and the air moves w dt, and the ground velocity at the end is the
turned air velocity plus w (exact for a steady wind; with w = 0 the same as above).

`PredictionError` keeps each aircraft's previous report and, when a new one arrives, measures how
far the prediction from the previous report (over the vehicles' own clock between the two) lands
from it: the model's error, free of the link's latency. Pure math, no I/O; the station and a
replay of its log run the same code on the same numbers.
"""

from __future__ import annotations

import numpy as np

from fleet import angles

FLEET_IDS = 1 << 16  # fleet ids are id_offset + system id (fleet.link.network), 16 bits


def advance(positions: np.ndarray, velocities: np.ndarray, headings: np.ndarray,
            omega: np.ndarray, dt: np.ndarray, wind: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions (N, 2) m, headings (N,) rad and ground velocities (N, 2) m/s after dt (N,) s of
    turning at omega (N,) rad/s (CCW) from the ground velocities (N, 2) m/s in the steady
    `wind` (2,) or (N, 2) m/s (None: still air). dt <= 0 or NaN leaves a vehicle as it is."""
    dt = np.where(np.isfinite(dt) & (dt > 0), dt, 0.0)
    omega = np.where(np.isfinite(omega), omega, 0.0)
    turn = omega * dt
    half = 0.5 * turn
    air = velocities if wind is None else velocities - wind
    speed = np.hypot(air[:, 0], air[:, 1])
    course = np.arctan2(air[:, 1], air[:, 0])
    chord = speed * dt * np.sinc(half / np.pi)  # np.sinc(x) = sin(pi x) / (pi x)
    moved = positions + chord[:, None] * np.column_stack((np.cos(course + half),
                                                          np.sin(course + half)))
    c, s = np.cos(turn), np.sin(turn)
    turned = np.column_stack((air[:, 0] * c - air[:, 1] * s, air[:, 0] * s + air[:, 1] * c))
    if wind is not None:
        moved = moved + np.asarray(wind) * dt[:, None]
        turned = turned + wind
    moved = np.where(np.isfinite(moved), moved, positions)  # no velocity yet: where reported
    return moved, angles.wrap_pi(headings + turn), turned


def report_ages(stamps: np.ndarray, stamp_us: int, rate: float, horizon: float) -> np.ndarray:
    """(N,) vehicle seconds from each report's arrival to a tick, both as tlog times: `stamps`
    (N,) and `stamp_us` integer microseconds (0: no report, NaN), scaled by the clock `rate`
    (vehicle s per wall s) and held to [0, horizon]. The station and a replay of its tlog
    compute the same ages from the same integers."""
    stamps = np.asarray(stamps, dtype=np.int64)
    age = (stamp_us - stamps) * 1e-6 * rate
    return np.where(stamps > 0, np.clip(age, 0.0, horizon), np.nan)


def carried(positions: np.ndarray, velocities: np.ndarray, headings: np.ndarray,
            omega: np.ndarray, stamps: np.ndarray, stamp_us: int, rate: float, horizon: float,
            wind: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The reported positions (N, 2), headings (N,) and ground velocities (N, 2) carried forward
    to the tick at tlog time `stamp_us` (see report_ages), turning at omega (N,) in `wind`."""
    return advance(positions, velocities, headings, omega,
                   report_ages(stamps, stamp_us, rate, horizon), wind)


class PredictionError:
    """Per aircraft: how far each new report lands from the prediction made from the one before.

    `update` takes the latest reports of a set of aircraft (by fleet id) and the turn rate each
    was commanded, and returns, for those whose report is new since the last call, the distance
    (m) and heading difference (rad) between that report and the prediction from the previous
    one over the vehicle-clock time between them. A gap longer than `horizon` s (a lost link, a
    reboot) starts afresh rather than measuring a flight nobody predicted.
    """

    def __init__(self, horizon: float = 3.0, size: int = FLEET_IDS) -> None:
        self.horizon = horizon
        self._t = np.full(size, np.nan)
        self._pos = np.full((size, 2), np.nan)
        self._vel = np.full((size, 2), np.nan)
        self._head = np.full(size, np.nan)

    def update(self, ids: np.ndarray, t_reports: np.ndarray, positions: np.ndarray,
               velocities: np.ndarray, headings: np.ndarray, omega: np.ndarray,
               wind: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ids, distance m, |heading error| rad) of the aircraft among `ids` (N,) whose report
        time `t_reports` (N,) s (their own clock) is new; `omega` (N,) the turn rate each flew
        since its previous report, in the steady `wind` (2,) m/s (None: still air)."""
        ids = np.asarray(ids, dtype=np.intp)
        prev_t = self._t[ids]
        new = np.isfinite(t_reports) & ~(t_reports == prev_t)
        dt = t_reports - prev_t
        scored = new & np.isfinite(prev_t) & (dt > 0) & (dt <= self.horizon)
        k = np.flatnonzero(scored)
        guess, heading, _ = advance(self._pos[ids[k]], self._vel[ids[k]], self._head[ids[k]],
                                    omega[k], dt[k], wind)
        distance = np.hypot(*(guess - positions[k]).T)
        turned = np.abs(angles.wrap_pi(heading - headings[k]))
        fresh = ids[new]
        self._t[fresh] = t_reports[new]
        self._pos[fresh] = positions[new]
        self._vel[fresh] = velocities[new]
        self._head[fresh] = headings[new]
        ok = np.isfinite(distance)
        return ids[k][ok], distance[ok], turned[ok]
