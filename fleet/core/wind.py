"""The wind: each aircraft's, the swarm's estimate of it, and the ground speed it allows.

Each aircraft's wind is what ArduPlane reports in its WIND message (its AHRS estimate) when that
streams, else the air-data triangle: ground velocity less the airspeed along the nose,

    w_i = v_g,i - V_a,i (cos alpha_i, sin alpha_i)

(alpha_i the heading, the paper's angle). The swarm's estimate is the component-wise median over
the aircraft (one aircraft mid-turn, or with a bad airspeed, moves it little), smoothed over time
with a first-order filter of time constant TAU s of vehicle time; its spread is the median
distance of the aircraft's own winds from it. The estimate over a whole flight is the time mean
of the smoothed one.

Along a unit direction u, an aircraft of airspeed V in a wind w crabs to hold the line and makes
good the ground speed (DESIGN.md, Wind)

    g = w.u + sqrt(V^2 - |w|^2 + (w.u)^2)

and none (0) where that is not positive or the crosswind w - (w.u)u is faster than V. Angles:
the paper's (radians CCW from East) inside; `compass_from` names a wind by where it comes from in
degrees clockwise from North, as ArduPlane does. Pure numpy.
"""

from __future__ import annotations

import math

import numpy as np

TAU = 5.0  # s of vehicle time, the swarm estimate's smoothing


def air_data(velocities: np.ndarray, headings: np.ndarray, airspeeds: np.ndarray) -> np.ndarray:
    """(N, 2) m/s ENU: each aircraft's wind from its ground velocity (N, 2) m/s, heading (N,)
    rad and airspeed (N,) m/s; NaN where the airspeed is unknown (<= 0 or NaN)."""
    airspeeds = np.where(np.asarray(airspeeds, dtype=float) > 0, airspeeds, np.nan)
    air = airspeeds[:, None] * np.column_stack((np.cos(headings), np.sin(headings)))
    return np.asarray(velocities, dtype=float) - air


def aircraft_winds(reported: np.ndarray, ages: np.ndarray, velocities: np.ndarray,
                   headings: np.ndarray, airspeeds: np.ndarray, fresh: float) -> np.ndarray:
    """(N, 2) m/s: each aircraft's wind, its autopilot's own (`reported` (N, 2), arrived `ages`
    (N,) s ago) where younger than `fresh` s, else the air-data triangle (see air_data)."""
    own = np.all(np.isfinite(reported), axis=1) & (ages < fresh)
    if own.all():
        return reported
    return np.where(own[:, None], reported, air_data(velocities, headings, airspeeds))


def compass_from(wind) -> float:
    """Degrees, clockwise from North in [0, 360), the wind (2,) m/s ENU comes from."""
    return math.degrees(math.atan2(-wind[0], -wind[1])) % 360.0


def ground_speed(u, wind, airspeed: float) -> float:
    """m/s made good along the unit direction u (2,) by an aircraft of `airspeed` m/s crabbing
    in the wind (2,) m/s; 0 where it cannot make progress along u."""
    u = np.asarray(u, dtype=float)
    w = np.asarray(wind, dtype=float)
    along = float(w @ u)
    root = airspeed * airspeed - float(w @ w) + along * along
    if not root >= 0.0:
        return 0.0
    return max(along + math.sqrt(root), 0.0)


def describe(wind) -> str:
    """'8.0 m/s from 323 deg' for the wind (2,) m/s ENU."""
    speed = math.hypot(wind[0], wind[1])
    if speed < 0.05:
        return "calm"
    return f"{speed:.1f} m/s from {compass_from(wind):.0f} deg"


class WindEstimate:
    """The swarm's wind, from its aircraft's own winds at each control tick.

    Attributes:
        vector: (2,) m/s ENU, the smoothed estimate (NaN until the first aircraft's wind).
        spread: m/s, the median distance of the aircraft's winds from the tick's median.
        count: how many aircraft gave a wind at the last update.
        since: vehicle time (s) of the first estimate (NaN before).
    """

    def __init__(self, tau: float = TAU) -> None:
        self.tau = tau
        self.vector = np.full(2, np.nan)
        self.spread = math.nan
        self.count = 0
        self.since = math.nan
        self._t = math.nan
        self._sum = np.zeros(2)
        self._span = 0.0

    @property
    def known(self) -> bool:
        return bool(np.all(np.isfinite(self.vector)))

    def or_calm(self) -> np.ndarray:
        """(2,) the estimate, or no wind before there is one."""
        return self.vector if self.known else np.zeros(2)

    def update(self, t: float, winds: np.ndarray) -> None:
        """Take the aircraft's winds (N, 2) m/s (rows with NaN are skipped) at vehicle time
        `t` s."""
        ok = np.all(np.isfinite(winds), axis=1)
        self.count = int(ok.sum())
        if not self.count:
            return
        winds = winds[ok]
        median = np.median(winds, axis=0)
        self.spread = float(np.median(np.hypot(*(winds - median).T)))
        if not self.known:
            self.vector, self.since = median, t
        else:
            dt = max(t - self._t, 0.0)
            self._sum += self.vector * dt
            self._span += dt
            self.vector = self.vector + (median - self.vector) * (1.0 - math.exp(-dt / self.tau))
        self._t = t

    def mean(self) -> np.ndarray:
        """(2,) m/s, the time mean of the estimate so far (the estimate itself before any time
        passed; NaN before any)."""
        if self._span > 0:
            return self._sum / self._span
        return self.vector.copy()
