"""Per-swarm statistics of a simulation, gathered on the fly, and their summary.

For each swarm and each epsilon (metres): the first time the centroid comes within epsilon of the
source, whether it stays within after that, and the settle time (the t_0 of the paper's Problem
2.1: the last entry, when the centroid is inside at the end). Also the distance at the start d0,
the mean orbit radius over the last part of the run, and the largest geometry deformation
max_t max_i |x_i(t) - x_i(0)| (metres).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SwarmStats:
    """Statistics of S swarms for E neighbourhoods. Times in seconds, lengths in metres.

    epsilons (E,); d0 (S,) initial centroid distance to the source; first_time (S, E), NaN when
    never reached; stays (S, E) reached and never left again; settle_time (S, E) last entry when
    inside at the end, else NaN; orbit_radius (S,) mean distance over the tail of the run;
    final_distance (S,); deformation (S,) max |x_i(t) - x_i(0)| (0 for free dynamics).
    """

    epsilons: np.ndarray
    d0: np.ndarray
    first_time: np.ndarray
    stays: np.ndarray
    settle_time: np.ndarray
    orbit_radius: np.ndarray
    final_distance: np.ndarray
    deformation: np.ndarray

    def straight_line_bound(self, speed: float) -> np.ndarray:
        """(d0 - epsilon) / u_r (S, E): no swarm whose centroid moves at most u_r is faster.

        NaN where the swarm starts inside epsilon (the ratio is undefined there).
        """
        gap = self.d0[:, None] - self.epsilons[None, :]
        return np.where(gap > 0, gap / speed, np.nan)

    def time_ratio(self, speed: float) -> np.ndarray:
        """first_time / straight_line_bound (S, E); NaN when not reached or started inside."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.first_time / self.straight_line_bound(speed)


def hermite(c0, c1, v0, v1, h, tau):
    """Cubic Hermite point at fraction tau (..., 1) of a step of h seconds."""
    t2, t3 = tau * tau, tau * tau * tau
    return (
        (2 * t3 - 3 * t2 + 1) * c0
        + (t3 - 2 * t2 + tau) * h * v0
        + (-2 * t3 + 3 * t2) * c1
        + (t3 - t2) * h * v1
    )


def crossing_fraction(c0, c1, v0, v1, h, source, eps, iterations: int = 26) -> np.ndarray:
    """Fraction of the step at which |c(tau) - source| = eps, c the Hermite curve.

    c0, c1, v0, v1 (K, 2) centroids and velocities at both ends, h seconds (a number or (K, 1)),
    eps (K,); the distance is
    >= eps at the start and < eps at the end. Bisection, so it cannot leave the step; 26 halvings
    locate it to 1.5e-8 of the step.
    """
    lo = np.zeros((len(eps), 1))
    hi = np.ones((len(eps), 1))
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        d = np.linalg.norm(hermite(c0, c1, v0, v1, h, mid) - source, axis=-1)
        outside = (d >= eps)[:, None]
        lo = np.where(outside, mid, lo)
        hi = np.where(outside, hi, mid)
    return 0.5 * (lo + hi)[:, 0]


class Tracker:
    """Accumulates SwarmStats step by step for S swarms (used by fleet.sim.simulate)."""

    def __init__(self, source, epsilons: Sequence[float], c0, offsets0, tail_start: float):
        self.source = np.asarray(source, dtype=float)
        self.eps = np.asarray(epsilons, dtype=float)
        self.offsets0 = offsets0
        self.tail_start = tail_start
        d0 = np.linalg.norm(c0 - self.source, axis=-1)
        self.d0 = d0
        inside = d0[:, None] < self.eps[None, :]
        self.inside = inside
        self.first = np.where(inside, 0.0, np.nan)
        self.settle = self.first.copy()
        self.left = np.zeros_like(inside)
        self.tail_sum = np.zeros(len(d0))
        self.tail_time = np.zeros(len(d0))
        self.deform = np.zeros(len(d0))
        self.last_d = d0.copy()

    def update(self, t0: float, h: float, c0, c1, v0, v1, offsets1=None) -> None:
        """One step of h seconds from t0 for every swarm: centroids c0 -> c1 (S, 2), velocities
        v0, v1 (S, 2), offsets x_i at the end (S, N, 2) or None when the geometry is rigid."""
        self.update_some(slice(None), t0, h, c0, c1, v0, v1, offsets1)

    def update_some(self, sel, t0, h, c0, c1, v0, v1, offsets1=None) -> None:
        """One step of the swarms `sel` (an index array or a slice): from t0 for h seconds
        (numbers, or one per swarm for an adaptive integrator), the rest as in `update`."""
        d1 = np.linalg.norm(c1 - self.source, axis=-1)
        inside1 = d1[:, None] < self.eps[None, :]
        was = self.inside[sel]
        entering = inside1 & ~was
        if entering.any():
            s, e = np.nonzero(entering)
            hk = np.broadcast_to(h, d1.shape)[s][:, None]
            tau = crossing_fraction(c0[s], c1[s], v0[s], v1[s], hk, self.source, self.eps[e])
            t_cross = np.broadcast_to(t0, d1.shape)[s] + tau * hk[:, 0]
            first, settle = self.first[sel], self.settle[sel]
            first[s, e] = np.where(np.isnan(first[s, e]), t_cross, first[s, e])
            settle[s, e] = t_cross
            self.first[sel], self.settle[sel] = first, settle
        exiting = was & ~inside1
        if exiting.any():
            self.left[sel] |= exiting
            settle = self.settle[sel]
            settle[exiting] = np.nan
            self.settle[sel] = settle
        self.inside[sel] = inside1
        in_tail = np.where(np.asarray(t0 + h) > self.tail_start, h, 0.0)
        if np.any(in_tail):
            self.tail_sum[sel] += d1 * in_tail
            self.tail_time[sel] += in_tail
        if offsets1 is not None:
            dev = np.linalg.norm(offsets1 - self.offsets0[sel], axis=-1).max(axis=-1)
            self.deform[sel] = np.maximum(self.deform[sel], dev)
        self.last_d[sel] = d1

    def result(self) -> SwarmStats:
        timed = self.tail_time > 0
        orbit = np.where(timed, self.tail_sum / np.where(timed, self.tail_time, 1.0),
                         self.last_d)
        return SwarmStats(
            epsilons=self.eps.copy(),
            d0=self.d0,
            first_time=self.first,
            stays=~np.isnan(self.first) & ~self.left,
            settle_time=self.settle,
            orbit_radius=orbit,
            final_distance=self.last_d,
            deformation=self.deform,
        )


def stats_from_events(
    source, epsilons, times, centroids, t_events, deformation: float, tail_start: float
) -> SwarmStats:
    """SwarmStats of one swarm from solve_ivp: `t_events` lists, for each epsilon in turn, the
    inward then the outward crossings; `centroids` (T, 2) sampled at `times` (T,)."""
    eps = np.asarray(epsilons, dtype=float)
    d = np.linalg.norm(np.asarray(centroids) - np.asarray(source, dtype=float), axis=-1)
    first, stays, settle = (np.full((1, len(eps)), np.nan) for _ in range(3))
    for k, e in enumerate(eps):
        entries = list(np.asarray(t_events[2 * k]))
        exits = np.asarray(t_events[2 * k + 1])
        if d[0] < e:
            entries.insert(0, 0.0)
        if entries:
            first[0, k] = entries[0]
            stays[0, k] = not np.any(exits > entries[0])
            if not np.any(exits > entries[-1]):
                settle[0, k] = entries[-1]
    tail = times >= tail_start
    return SwarmStats(
        epsilons=eps,
        d0=d[:1],
        first_time=first,
        stays=stays == 1.0,
        settle_time=settle,
        orbit_radius=np.array([d[tail].mean() if tail.any() else d[-1]]),
        final_distance=d[-1:],
        deformation=np.array([float(deformation)]),
    )


def summarize(stats: SwarmStats, speed: float | None = None) -> dict:
    """Fractions, medians and 90th percentiles as plain numbers (JSON-ready).

    Per epsilon: reached (fraction that came within), stays (fraction that never left after),
    settled (inside at the end), median/p90 first time, and with `speed` the median/p90 ratio to
    the straight-line bound. Orbit radius and deformation: median, p90 and max over swarms.
    """

    def q(a, p):
        a = a[np.isfinite(a)]
        return float(np.percentile(a, p)) if a.size else None

    out: dict = {"swarms": int(len(stats.d0)), "epsilon": {}}
    for k, e in enumerate(stats.epsilons):
        t = stats.first_time[:, k]
        row = {
            "reached": float(np.mean(np.isfinite(t))),
            "stays": float(np.mean(stats.stays[:, k])),
            "settled": float(np.mean(np.isfinite(stats.settle_time[:, k]))),
            "time_median": q(t, 50),
            "time_p90": q(t, 90),
        }
        if speed is not None:
            r = stats.time_ratio(speed)[:, k]
            row["ratio_median"] = q(r, 50)
            row["ratio_p90"] = q(r, 90)
        out["epsilon"][f"{e:g}"] = row
    for name in ("orbit_radius", "deformation", "final_distance", "d0"):
        a = getattr(stats, name)
        out[name] = {"median": q(a, 50), "p90": q(a, 90), "max": float(np.max(a))}
    return out


def crossing_events(centre, source: np.ndarray, epsilons: Sequence[float]) -> list:
    """solve_ivp events of the centroid `centre(y)` entering, then leaving, each epsilon disc
    around `source` (in that order for each epsilon, as stats_from_events reads them)."""
    events = []
    for eps in epsilons:
        for direction in (-1.0, 1.0):
            def event(_t, y, eps=eps):
                return float(np.hypot(*(centre(y) - source)) - eps)

            event.direction = direction
            events.append(event)
    return events
