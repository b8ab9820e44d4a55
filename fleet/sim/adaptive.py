"""An adaptive integrator for many swarms at once: Dormand-Prince 5(4), a step size per swarm.

The wrapped heading error jumps at +-pi, and near the source m_hat_d can swing round faster
than a robot turns, so robots' delta cross +-pi one after another. A fixed step that straddles
such a crossing loses an order, and where the crossings come close together the outcome hangs
on the smallest difference: on the paper's swarms RK4 at 0.05 s and a tight solve_ivp part ways
on about one swarm in ten. Here every swarm takes its own steps, rejected and shrunk wherever
the error estimate is above tolerance (at a crossing among them), as solve_ivp's RK45 does for
one swarm: the same tableau, error norm and step control, so at a tight tolerance both come
to the same trajectory.

The swarms still running are gathered each iteration, stepped together and scattered back, so
the cost follows the number of steps each swarm needs, not the slowest one's times all.
Crossings of the epsilon discs are timed on the cubic Hermite curve of the centroid over each
accepted step (fleet.sim.stats.Tracker); the recorded samples are that curve's points at the
record times, every robot likewise. Steps are at most `record_every` s. A step that would
shrink to nothing (under MIN_STEP of the time reached: the right-hand side has a singularity
the error control cannot pass) stops the run with a FleetError rather than spin.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fleet.errors import FleetError
from fleet.sim.dynamics import SimResult, _free_velocity, _System, swarm_major
from fleet.sim.stats import Tracker, hermite

# Dormand & Prince (1980), the RK5(4)7M pair: stage weights, 5th-order weights (also the last
# stage, evaluated at the new point: first same as last) and the error weights b5 - b4. The
# right-hand side does not depend on time (the field is still), so the nodes are not needed.
_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
)
_B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)
_E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
MIN_STEP = 1e-12  # of max(1, t): solve_ivp's "required step size is less than spacing"


def simulate_adaptive(
    field,
    positions: np.ndarray,
    dynamics,
    duration: float,
    headings: np.ndarray | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-9,
    epsilons: Sequence[float] = (1.0, 2.0),
    tail: float = 0.2,
    record_every: float = 0.1,
    record: Sequence[int] = (),
) -> SimResult:
    """Integrate S swarms for `duration` s, each with its own Dormand-Prince steps, to `rtol`
    and `atol` (per state element, as solve_ivp). The arguments and the result are those of
    fleet.sim.dynamics.simulate; the feed-forward "estimate", a filter sampled once per fixed
    step, has no adaptive form (ValueError)."""
    if getattr(dynamics, "feed_forward", "none") == "estimate":
        raise ValueError("the feed-forward estimate is sampled once a fixed step: "
                         "integrate it with RK4")
    if not (duration > 0 and rtol > 0 and atol > 0 and record_every > 0):
        raise ValueError(f"duration, rtol, atol and record_every must be positive, got "
                         f"{duration}, {rtol}, {atol}, {record_every}")
    pos = swarm_major(positions)
    if pos.ndim != 3 or pos.shape[-1] != 2:
        raise ValueError(f"positions must have shape (S, N, 2), got {pos.shape}")
    system = _System(field, dynamics, pos, headings)
    run = _Run(system, duration, rtol, atol, record_every, np.asarray(record, dtype=int))
    c = system.centre(system.state0)
    tracker = Tracker(np.asarray(field.source, dtype=float), epsilons, c, system.offsets0,
                      tail_start=duration * (1 - tail))
    run.loop(tracker)
    state = run.state
    return SimResult(
        stats=tracker.result(),
        times=run.times,
        centroids=run.cents,
        positions=run.robots,
        record=run.rec,
        final_positions=system.robots(state, slice(None)),
        final_headings=state[1] if system.unicycle else None,
    )


class _Run:
    """The state of every swarm, its time, step size and last derivative, and the samples."""

    def __init__(self, system: _System, duration: float, rtol: float, atol: float,
                 record_every: float, rec: np.ndarray) -> None:
        self.system, self.duration, self.rtol, self.atol = system, duration, rtol, atol
        self.h_max = record_every
        self.state = tuple(np.array(y) for y in system.state0)
        count = len(system.offsets0)
        self.t = np.zeros(count)
        self.batch = np.arange(count)  # the swarms of the batch being stepped
        self.k, self.v = self.derivative(self.state)
        self.h = self.first_step()
        self.rejected = np.zeros(count, dtype=bool)
        self.times = np.append(np.arange(0.0, duration, record_every), duration)
        self.times = self.times[np.r_[True, np.diff(self.times) > 1e-9 * duration]]
        c = system.centre(self.state)
        self.cents = np.repeat(c[:, None, :], len(self.times), axis=1)
        self.rec = rec
        self.robots = np.repeat(system.robots(self.state, rec)[:, None], len(self.times), axis=1)
        self.slot = {int(s): j for j, s in enumerate(rec)}

    def derivative(self, state: tuple) -> tuple[tuple, np.ndarray]:
        """(derivatives, centroid velocities) of the batch of swarms `self.batch` at `state`."""
        system = self.system
        if system.unicycle:  # no per-swarm state in the right-hand side but the geometry
            return system.rhs(state)
        v = _free_velocity(system.field, system.dynamics, state[0], system.offsets0[self.batch])
        return (v,), v

    def first_step(self) -> np.ndarray:
        """A first step per swarm (Hairer, Norsett & Wanner's rule, as solve_ivp's)."""
        scale = _scales(self.state, self.state, self.rtol, self.atol)
        d0 = _rms(self.state, scale)
        d1 = _rms(self.k, scale)
        h0 = np.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / np.maximum(d1, 1e-300))
        h0 = np.minimum(h0, self.h_max)
        y1 = tuple(y + _col(h0, y) * k for y, k in zip(self.state, self.k, strict=True))
        k1, _ = self.derivative(y1)
        d2 = _rms(tuple(b - a for a, b in zip(self.k, k1, strict=True)), scale) / h0
        big = np.maximum(d1, d2)
        h1 = np.where(big <= 1e-15, np.maximum(1e-6, h0 * 1e-3), (0.01 / np.maximum(big, 1e-300))
                      ** (1 / 5))
        return np.minimum(np.minimum(100 * h0, h1), self.h_max)

    def loop(self, tracker: Tracker) -> None:
        """Step every swarm to the end, feeding the tracker and the samples each accepted step."""
        while True:
            live = np.nonzero(self.t < self.duration * (1 - 1e-12))[0]
            if live.size == 0:
                return
            self.batch = live
            self.step(live, tracker)

    def step(self, idx: np.ndarray, tracker: Tracker) -> None:
        """One trial step of the swarms `idx`, each of its own size; the accepted ones move."""
        y0 = tuple(swarm_major(y[idx]) for y in self.state)
        k1 = tuple(swarm_major(k[idx]) for k in self.k)
        v0 = self.v[idx]
        t0 = self.t[idx]
        h = np.minimum(np.minimum(self.h[idx], self.h_max), self.duration - t0)
        ks = [k1]
        for row in _A[1:]:
            y = tuple(a + sum(_col(h * w, a) * kk[j] for w, kk in zip(row, ks, strict=True))
                      for j, a in enumerate(y0))
            ks.append(self.derivative(y)[0])
        y1 = tuple(a + sum(_col(h * w, a) * kk[j] for w, kk in zip(_B, ks, strict=True)
                           if w) for j, a in enumerate(y0))
        k7, v1 = self.derivative(y1)
        ks.append(k7)
        err = tuple(_col(h, a) * sum(w * kk[j] for w, kk in zip(_E, ks, strict=True) if w)
                    for j, a in enumerate(y0))
        norm = _rms(err, _scales(y0, y1, self.rtol, self.atol))
        ok = norm < 1.0
        factor = np.where(norm == 0, MAX_FACTOR, SAFETY * np.maximum(norm, 1e-300) ** -0.2)
        grow = np.where(self.rejected[idx], 1.0, MAX_FACTOR)
        self.h[idx] = h * np.where(ok, np.minimum(grow, factor), np.maximum(MIN_FACTOR, factor))
        self.rejected[idx] = ~ok
        stuck = ~ok & (self.h[idx] < MIN_STEP * np.maximum(1.0, t0))
        if stuck.any():
            s = int(idx[np.argmax(stuck)])
            raise FleetError(f"rk45: swarm {s}'s step shrank below {MIN_STEP:g} s at "
                             f"t = {self.t[s]:.6g} s (a singular right-hand side); "
                             "integrate it with rk4")
        if not ok.any():
            return
        sel, moved = idx[ok], np.nonzero(ok)[0]
        c0 = self.system.centre(tuple(a[moved] for a in y0))
        y1 = tuple(a[moved] for a in y1)
        c1 = self.system.centre(y1)
        hs, ts, v0, v1 = h[moved], t0[moved], v0[moved], v1[moved]
        k7 = tuple(k[moved] for k in k7)
        tracker.update_some(sel, ts, hs, c0, c1, v0, v1, self.system.offsets(y1, c1))
        self.sample(sel, ts, hs, (c0, c1, v0, v1), tuple(a[moved] for a in y0), y1,
                    tuple(k[moved] for k in k1), k7)
        for full, part in zip(self.state, y1, strict=True):
            full[sel] = part
        for full, part in zip(self.k, k7, strict=True):
            full[sel] = part
        self.v[sel] = v1
        self.t[sel] = ts + hs

    def sample(self, sel, ts, hs, centroid, y0, y1, k0, k1) -> None:
        """The record times inside each accepted step: centroids and the recorded robots, on
        the cubic Hermite curves of the step (at most two times: the last gap, up to the
        end, may be shorter than a step)."""
        first = np.searchsorted(self.times, ts, side="right")  # the first record time after t0
        last = np.searchsorted(self.times, ts + hs * (1 + 1e-12), side="right")
        for extra in range(int(np.max(last - first, initial=0))):
            w = np.nonzero(first + extra < last)[0]
            j = first[w] + extra
            tau = np.clip((self.times[j] - ts[w]) / hs[w], 0.0, 1.0)[:, None]
            c0, c1, v0, v1 = (a[w] for a in centroid)
            self.cents[sel[w], j] = hermite(c0, c1, v0, v1, hs[w][:, None], tau)
            self._sample_robots(sel, w, j, tau[:, 0], hs, y0, y1, k0, k1)

    def _sample_robots(self, sel, w, j, tau, hs, y0, y1, k0, k1) -> None:
        """The recorded swarms among those sampled (`w`, at record slots `j`)."""
        for m, jm, tm in zip(w, j, tau, strict=True):
            slot = self.slot.get(int(sel[m]))
            if slot is None:
                continue
            if self.system.unicycle:  # positions, whose derivatives are the velocities
                self.robots[slot, jm] = hermite(y0[0][m], y1[0][m], k0[0][m], k1[0][m],
                                                hs[m], tm)
            else:
                self.robots[slot, jm] = self.cents[sel[m], jm] + self.system.offsets0[sel[m]]


def _col(h: np.ndarray, like: np.ndarray) -> np.ndarray:
    """h (K,) shaped to broadcast against an array (K, ...)."""
    return h.reshape(h.shape + (1,) * (like.ndim - 1))


def _scales(y0: tuple, y1: tuple, rtol: float, atol: float) -> tuple:
    return tuple(atol + rtol * np.maximum(np.abs(a), np.abs(b)) for a, b in zip(y0, y1,
                                                                                  strict=True))


def _rms(parts: tuple, scales: tuple) -> np.ndarray:
    """Root mean square over every element of each swarm's state (K,), as solve_ivp's norm."""
    total = sum(np.sum((p / s).reshape(len(p), -1) ** 2, axis=1)
                for p, s in zip(parts, scales, strict=True))
    count = sum(int(np.prod(p.shape[1:])) for p in parts)
    return np.sqrt(total / count)
