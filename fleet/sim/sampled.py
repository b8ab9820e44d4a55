"""The sampled-data simulator: the law as the station flies it, once per control tick, with
noisy sensors.

`fleet.sim.dynamics` integrates the paper's continuous law. A station reads its sensors and
commands turn rates `rate_hz` times a second, and holds each command until the next tick; with
noisy readings the noise is drawn once per tick, so the tick rate is part of the sensor model.
Here every tick of `tick` seconds, for S swarms at once:

1. readings sigma(r_i) + n_i, n_i ~ N(0, noise_std^2), independent per robot and tick;
2. L_hat of those readings (fleet.core.seeking), turned by an angle uniform in
   +-heading_noise per swarm and tick (the bearing error other source-seeking work models);
3. fleet.core.guidance: the Kalman filter of L_hat, the faint-plume search, m_d;
4. omega_i = -k_gamma delta_i (+ the feed-forward estimate, faded by the filtered L_hat's
   trust), saturated, held over the tick;
5. every unicycle flies the exact arc of its constant turn rate for the tick (no integration
   error: positions and headings are the closed form of eq. 2 under a constant omega).

In wind (the dynamics' fleet.sim.wind.SimWind) the air carries each robot by its wind over
the tick, taken at the tick's midpoint (exact for a steady wind), the central law forms L_hat
in the mean wind (gradient "crosswind"; consensus forms eq. 4, which needs none), and under
steer "course" delta is measured from the course made good and omega is flown as a course rate,
as in fleet.sim.dynamics.

With `comms` (fleet.core.consensus) there is no central L_hat: steps 2-3 are each robot's own
m_d^i by consensus with the robots it hears, and omega_i = -k_gamma delta_i steers toward it (no
filter, search or feed-forward). The central m_d is still formed, to measure how far the robots'
own directions are from it: the result's consensus["worst_angle"] (S,) rad, the largest angle of
any robot's m_d^i to it after `settle` s, and consensus["split"] (S,), the fraction of the ticks
the swarm's comms graph was in parts.

The statistics are fleet.sim.stats', the same as `simulate`'s. Noise comes from a seeded
generator, so a run is reproducible.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fleet.angles import wrap_pi
from fleet.core import feedforward, seeking
from fleet.core.consensus import CommsConfig, ConsensusEstimator, graph
from fleet.core.guidance import Guidance, GuidanceConfig
from fleet.sim.dynamics import SimResult, UnicycleDynamics, step_count, swarm_major
from fleet.sim.stats import Tracker
from fleet.sim.wind import heading_rates, steered


@dataclass(frozen=True)
class SampledLaw:
    """The sensor and the law at each tick. tick: seconds between ticks. guidance: noise,
    filter and search (fleet.core.guidance; its speed and k_gamma are the dynamics'). seed:
    of the noise. comms: each robot its own m_d by consensus (fleet.core.consensus), or None
    for the central law. settle: seconds after which `worst_angle` is measured."""

    tick: float = 0.1
    guidance: GuidanceConfig = GuidanceConfig()
    seed: int = 0
    comms: CommsConfig | None = None
    settle: float = 1.0


def arc(pos: np.ndarray, alpha: np.ndarray, omega: np.ndarray, speed: float, h: float):
    """Unicycles at pos (..., N, 2), alpha (..., N) flying at `speed` m/s with a constant turn
    rate omega (..., N) rad/s for h seconds: the new (pos, alpha), exactly."""
    half = 0.5 * omega * h
    chord = speed * h * np.sinc(half / np.pi)  # |displacement|: sin(half) / half, 1 at 0
    mid = alpha + half
    return pos + chord[..., None] * np.stack([np.cos(mid), np.sin(mid)], axis=-1), alpha + 2 * half


def _turned(l_hat: np.ndarray, bound: float, rng: np.random.Generator) -> np.ndarray:
    """l_hat (S, 2) each turned by an angle uniform in +-bound rad."""
    if bound <= 0:
        return l_hat
    phi = rng.uniform(-bound, bound, l_hat.shape[:-1])
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([c * l_hat[..., 0] - s * l_hat[..., 1], s * l_hat[..., 0] + c * l_hat[..., 1]],
                    axis=-1)


class _Law:
    """The per-tick law of S swarms: readings, guidance, feed-forward, turn rates."""

    def __init__(self, field, dyn: UnicycleDynamics, law: SampledLaw, pos: np.ndarray,
                 h: float) -> None:
        s = len(pos)
        self.field, self.dyn, self.law, self.h = field, dyn, law, h  # h: the tick flown, s
        self.rng = np.random.default_rng(law.seed)
        cfg = law.guidance
        limit = math.inf if dyn.max_rate is None else dyn.max_rate
        self.guidance = Guidance(GuidanceConfig(**{**vars(cfg), "speed": dyn.speed,
                                                   "k_gamma": dyn.k_gamma, "max_rate": limit}),
                                 (s,))
        self.turn = (feedforward.TurnEstimate(dyn.feed_tau or 2 * h,
                                              feedforward.default_limit(dyn.k_gamma), (s,))
                     if dyn.feed_forward == "estimate" else None)
        self.m_d = np.tile([1.0, 0.0], (s, 1))
        self.first = True
        self.searching = np.zeros(s)  # ticks spent searching, per swarm
        self.consensus = (None if law.comms is None else
                          ConsensusEstimator(law.comms, np.random.default_rng(law.seed + 1)))
        self.worst_angle = np.zeros(s)  # rad, largest angle of any m_d^i to the central m_d
        self.split = np.zeros(s)  # ticks each swarm's graph was in parts
        self.ticks = 0

    def omega(self, pos: np.ndarray, alpha: np.ndarray, t: float = 0.0) -> np.ndarray:
        """The heading rates (S, N) rad/s of the tick at time `t` (s)."""
        cfg = self.law.guidance
        values = self.field.value(pos)
        if cfg.noise_std > 0:
            values = values + self.rng.normal(0.0, cfg.noise_std, values.shape)
        wind = self.dyn.wind
        mean = None if wind is None else np.broadcast_to(wind.mean(t), (len(pos), 2))
        angles, good = (alpha, None) if wind is None else steered(self.dyn, alpha, mean)
        if self.consensus is not None:
            omega = self._distributed(pos, angles, values)
        else:
            omega = self._central(pos, angles, values, mean)
        return omega if wind is None else heading_rates(self.dyn, omega, alpha, good)

    def _central(self, pos: np.ndarray, angles: np.ndarray, values: np.ndarray,
                 wind: np.ndarray | None) -> np.ndarray:
        """The turn rates of the steered `angles` toward the central m_d, in the mean `wind`."""
        cfg = self.law.guidance
        l_hat = _turned(seeking.ascending_direction(pos, values, gradient=cfg.gradient,
                                                    wind=wind), cfg.heading_noise, self.rng)
        if self.first:  # the first direction: no previous one to hold
            self.m_d, _ = seeking.guiding_direction(l_hat, scale=seeking.reading_scale(
                pos, values, gradient=cfg.gradient, wind=wind))
        g = self.guidance.step(pos, values, l_hat, 0.0 if self.first else self.h, self.m_d,
                               wind=wind)
        self.first = False
        self.m_d = np.where((g.valid | g.searching)[:, None], g.m_d, self.m_d)
        self.searching += g.searching
        delta = seeking.heading_error(angles, g.m_d)
        feed = 0.0
        if self.turn is not None:
            weight = feedforward.trust(g.l_hat, g.noise, g.valid)
            feed = self.turn.update(g.m_d, g.valid, self.h, weight)
        return seeking.turn_rate(delta, self.dyn.k_gamma, self.dyn.max_rate, feed)


    def _distributed(self, pos: np.ndarray, angles: np.ndarray, values: np.ndarray
                     ) -> np.ndarray:
        """Each robot's turn of its steered `angles` toward its own m_d^i
        (fleet.core.consensus)."""
        self.ticks += 1
        active = np.ones(values.shape, dtype=bool)
        heard = graph(pos, active, self.law.comms)
        own = self.consensus.tick(pos, values, active, heard)
        labels = self.consensus.labels  # the parts, found by the tick: each its smallest index
        self.split += (labels != labels[:, :1]).any(axis=-1)
        central, _ = seeking.guiding_direction(seeking.ascending_direction(pos, values))
        if self.ticks * self.h > self.law.settle:
            cos = np.clip(np.einsum("sni,si->sn", own, central), -1.0, 1.0)
            self.worst_angle = np.fmax(self.worst_angle, np.arccos(cos).max(axis=-1))
        delta = wrap_pi(angles - np.arctan2(own[..., 1], own[..., 0]))
        return seeking.turn_rate(np.nan_to_num(delta), self.dyn.k_gamma, self.dyn.max_rate)


def _ground_centroid(dyn: UnicycleDynamics, alpha: np.ndarray, t: float) -> np.ndarray:
    """The centroid velocity (S, 2) m/s over ground at time `t` (s): air plus wind."""
    vel = seeking.unicycle_velocity(alpha, dyn.speed)
    return seeking.centroid(vel if dyn.wind is None else vel + dyn.wind.at(t, alpha.shape))


def simulate_sampled(field, positions: np.ndarray, headings: np.ndarray, dyn: UnicycleDynamics,
                     law: SampledLaw, duration: float, epsilons: Sequence[float] = (1.0, 2.0),
                     tail: float = 0.2, record_every: float = 0.1, record: Sequence[int] = ()
                     ) -> tuple[SimResult, np.ndarray]:
    """S swarms (positions (S, N, 2) metres, headings (S, N) rad) for `duration` seconds under
    the sampled law. Returns the SimResult (as fleet.sim.dynamics.simulate) and the fraction
    of the run each swarm spent searching (S,)."""
    if dyn.heading != "wrapped":
        raise ValueError("the sampled law flies the wrapped heading error, as the station does")
    if dyn.feed_forward == "exact":
        raise ValueError('the sampled law has no analytic omega_d: feed_forward "exact" is for '
                         "the continuous simulator")
    pos, alpha = swarm_major(positions), swarm_major(headings)
    steps = step_count(duration, law.tick)
    h = duration / steps
    every = max(1, round(record_every / h))
    rec = np.asarray(record, dtype=int)
    c = seeking.centroid(pos)
    tracker = Tracker(np.asarray(field.source, dtype=float), epsilons, c,
                      pos - c[:, None, :], tail_start=duration * (1 - tail))
    control = _Law(field, dyn, law, pos, h)
    v0 = _ground_centroid(dyn, alpha, 0.0)
    times, cents, robots = [0.0], [c], [pos[rec]]
    for n in range(steps):
        pos, alpha = arc(pos, alpha, control.omega(pos, alpha, n * h), dyn.speed, h)
        if dyn.wind is not None:  # the air's carry over the tick, at its midpoint
            pos = pos + h * dyn.wind.at((n + 0.5) * h, alpha.shape)
        c1 = seeking.centroid(pos)
        v1 = _ground_centroid(dyn, alpha, (n + 1) * h)
        tracker.update(n * h, h, c, c1, v0, v1, pos - c1[:, None, :])
        c, v0 = c1, v1
        if (n + 1) % every == 0 or n + 1 == steps:
            times.append((n + 1) * h)
            cents.append(c1)
            robots.append(pos[rec])
    result = SimResult(stats=tracker.result(), times=np.array(times),
                       centroids=np.stack(cents, axis=1), positions=np.stack(robots, axis=1),
                       record=rec, final_positions=pos, final_headings=alpha,
                       consensus=None if control.consensus is None else {
                           "worst_angle": control.worst_angle, "split": control.split / steps})
    return result, control.searching / steps
