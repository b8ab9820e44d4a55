"""The offline simulator: many swarms at once under the paper's two dynamics (section 3).

Free dynamics (Theorem 3.1, Corollary 3.2): every robot moves with L_hat (or the exact L), so the
geometry X never changes and only the centroid is integrated:  r_c' = L_hat(r_c, X).

Constant-speed unicycles (eq. 2, Theorem 3.5 with m_hat_d of eq. 11; in wind, fleet.sim.wind):
    r_i' = u_r (cos a_i, sin a_i),   a_i' = omega_i = -k_gamma delta_i  (saturated at max_rate).
The heading error, two ways (`UnicycleDynamics.heading`):
- "wrapped" (default) is what the station does each tick: delta_i = seeking.heading_error in
  (-pi, pi], so every robot turns the short way toward m_hat_d. It jumps at +-pi (a robot
  flying exactly away from m_hat_d), where a fixed-step integrator loses an order for that
  step. A robot there is at a parting of the ways (either side turns away from it), so two
  integrators can send it different ways: on 30 of the paper's swarms, RK4 at 0.05 s and a
  tight solve_ivp (rtol 1e-10) agree within 0.01 s on both epsilons for 27. theta_d is held
  still in this form (it is not used), which keeps the system non-stiff.
- "augmented" is the paper's augmented system (eq. 9): delta_{i,*} = a_i - theta_d, where
  theta_d is a continuous angle of m_hat_d carried as a state with theta_d' = omega_d (Lemma
  3.3, computed exactly from the field's gradient), started as eq. 9 says from delta_*(0) =
  delta(0) in (-pi, pi] (each heading taken on the branch within pi of theta_d(0)). The
  right-hand side is then smooth, and delta_j - delta_i = a_j - a_i decays as e^{-k t}, so the
  deformation bound |x_i(t) - x_i(0)| <= 2 pi u_r / k_gamma (Corollary A.2) holds exactly.
  theta_d serves only to pick the branch of angle(m_hat_d) (within pi of theta_d), so an error
  in integrating omega_d cannot change the control law. delta_* is never wrapped again: when
  m_hat_d swings by more than pi (near the source), robots turn the long way and loop.

Everything is vectorised over S swarms of N robots: positions (S, N, 2) metres ENU, headings
(S, N) radians counter-clockwise from East, and calls the same fleet.seeking functions as the
station. `simulate` integrates with fixed-step RK4; `simulate_reference` integrates one swarm
with scipy's solve_ivp (RK45, as the paper) and finds the epsilon crossings with events.
Statistics (fleet.sim.stats) are accumulated on the fly so no full history is kept.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fleet.angles import wrap_pi
from fleet.core import feedforward, seeking
from fleet.sim.stats import SwarmStats, Tracker, crossing_events, stats_from_events
from fleet.sim.wind import SimWind, windy_rhs

HEADINGS = ("wrapped", "augmented")


@dataclass(frozen=True)
class FreeDynamics:
    """r_i' = L_hat (exact=False, measurable) or r_i' = L (exact=True, Prop. 2.3) for all i;
    L_hat formed as `gradient` says (fleet.core.seeking.GRADIENTS)."""

    exact: bool = False
    gradient: str = "paper"


@dataclass(frozen=True)
class UnicycleDynamics:
    """Constant speed `speed` m/s, turn rate -k_gamma delta (1/s), |omega| <= max_rate rad/s."""

    speed: float = 1.0
    k_gamma: float = 1.0
    max_rate: float | None = None
    heading: str = "wrapped"
    feed_forward: str = "none"  # "none", "estimate" or "exact" (fleet.core.feedforward)
    feed_tau: float = 0.0  # s, the estimate's low-pass time constant (0: two steps)
    gradient: str = "paper"  # how L_hat is formed (fleet.core.seeking.GRADIENTS)
    wind: SimWind | None = None  # moving air, r_i' = u_r m(a_i) + w_i(t) (fleet.sim.wind)
    steer: str = "course"  # delta from the course made good, or the heading

    def __post_init__(self) -> None:
        if self.wind is not None and (self.heading != "wrapped" or self.feed_forward != "none"):
            raise ValueError("in wind the unicycles fly the wrapped delta, no feed-forward")
        if self.heading not in HEADINGS:
            raise ValueError(f"heading must be one of {HEADINGS}, got {self.heading!r}")
        if self.feed_forward not in feedforward.MODES:
            raise ValueError(f"feed_forward must be one of {feedforward.MODES}, got "
                             f"{self.feed_forward!r}")
        if self.gradient not in seeking.GRADIENTS:
            raise ValueError(f"gradient must be one of {seeking.GRADIENTS}: {self.gradient!r}")
        if self.gradient != "paper" and (self.feed_forward == "exact"
                                         or self.heading == "augmented"):
            raise ValueError("the analytic omega_d (the feed-forward \"exact\", the augmented "
                             "heading) is that of the paper's L_hat: fly them with gradient "
                             "\"paper\"")

    @property
    def deformation_bound(self) -> float:
        """2 pi u_r / k_gamma metres (Corollary A.2), valid without a turn-rate limit."""
        return 2 * np.pi * self.speed / self.k_gamma


@dataclass(frozen=True)
class SimResult:
    """What `simulate` returns.

    stats: per-swarm statistics (fleet.sim_stats.SwarmStats).
    times: (T,) seconds of the recorded samples (every `record_every` seconds and the end).
    centroids: (S, T, 2) metres, the centroid of every swarm at those times.
    positions: (R, T, N, 2) metres, every robot of the swarms in `record` (R of them).
    record: indices of the swarms in `positions`.
    final_positions (S, N, 2) metres, final_headings (S, N) radians (None for free dynamics).
    consensus: the sampled law by consensus's (S,) "worst_angle" and "split" (fleet.sim.sampled).
    """

    stats: SwarmStats
    times: np.ndarray
    centroids: np.ndarray
    positions: np.ndarray
    record: np.ndarray
    final_positions: np.ndarray
    final_headings: np.ndarray | None
    consensus: dict | None = None


def _unicycle_rhs(field, dyn: UnicycleDynamics, pos, alpha, theta, clock=None, bias=None,
                  seen=None):
    """Derivatives (r', a', theta_d') of the augmented unicycle system and the centroid velocity.

    pos (..., N, 2), alpha (..., N), theta (...). Where |L_hat| vanishes (under 1e-12 of its
    scale), m_hat_d falls back to the direction theta_d (the last guiding direction; in the
    wrapped form, which holds theta_d still, the first one) and omega_d is 0. The feed-forward
    added to every omega: omega_d itself ("exact"), `bias` (...) rad/s held over the step
    ("estimate"), or none. `seen`, a dict, receives L_hat, m_d and valid. In wind, `clock` (...)
    s is the time, the robots move with the air, steer as `dyn.steer` says, and "crosswind"
    fits across the mean wind (the station's smoothed estimate, gusts left out)."""
    values = field.value(pos)
    known = None if dyn.wind is None or clock is None else dyn.wind.mean(clock)
    l_hat, scale = seeking.ascending_and_scale(pos, values, gradient=dyn.gradient, wind=known)
    last = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    m_d, valid = seeking.guiding_direction(l_hat, fallback=last, scale=scale)
    if dyn.heading == "augmented":
        # theta_d = branch of angle(m_d) nearest theta; delta_* = a - theta_d.
        delta = (alpha - theta[..., None]) + seeking.heading_error(theta[..., None], m_d)
    elif dyn.wind is None:
        delta = seeking.heading_error(alpha, m_d)
    else:
        return windy_rhs(dyn, pos, alpha, clock, m_d, seen, l_hat, valid, known)
    vel = swarm_major(seeking.unicycle_velocity(alpha, dyn.speed))
    v_c = seeking.centroid(vel)
    needed = dyn.feed_forward == "exact" or dyn.heading == "augmented"
    omega_d = (_omega_d(field, pos, values, vel, v_c, valid) if needed
               else np.zeros(np.shape(valid)))
    feed = {"exact": omega_d, "estimate": bias}.get(dyn.feed_forward)
    omega = seeking.turn_rate(delta, dyn.k_gamma, dyn.max_rate, 0.0 if feed is None else feed)
    if seen is not None:
        seen.update(l_hat=l_hat, m_d=m_d, valid=valid)
    # theta_d matters to the augmented form only; the wrapped one keeps it still, so that the
    # rare instants where |L| passes through 0 (omega_d unbounded) do not stiffen the system
    theta_rate = omega_d if dyn.heading == "augmented" else np.zeros_like(omega_d)
    return vel, omega, theta_rate, v_c


def _omega_d(field, pos, values, vel, v_c, valid) -> np.ndarray:
    """omega_d (...) rad/s, the turn rate of eq. 4's m_hat_d (Lemma 3.3), computed exactly from
    the field's gradient; 0 where m_hat_d is not valid."""
    # omega_d = (L x L') / |L|^2 with L = sum sigma_i x_i; the 1/(N D^2) factor only scales L
    # along itself and drops out of the cross product.
    x = pos - seeking.centroid(pos)[..., None, :]
    grad = swarm_major(field.gradient(pos))
    s_dot = np.einsum("...ni,...ni->...n", grad, vel)
    big_l = np.einsum("...n,...ni->...i", values, x)
    big_l_dot = np.einsum("...n,...ni->...i", s_dot, x) + np.einsum(
        "...n,...ni->...i", values, vel - v_c[..., None, :]
    )
    norm2 = np.einsum("...i,...i->...", big_l, big_l)
    cross = big_l[..., 0] * big_l_dot[..., 1] - big_l[..., 1] * big_l_dot[..., 0]
    return np.where(valid & (norm2 > 0), cross / np.where(norm2 > 0, norm2, 1.0), 0.0)


def _free_velocity(field, dyn: FreeDynamics, centre, offsets):
    """Centroid velocity L_hat or L at `centre` (..., 2) with fixed offsets (..., N, 2)."""
    pos = centre[..., None, :] + offsets
    if dyn.exact:
        return seeking.exact_ascending_direction(pos, field.gradient(centre))
    return seeking.ascending_direction(pos, field.value(pos), gradient=dyn.gradient)


def swarm_major(a) -> np.ndarray:
    """A copy of `a` (S, ...) laid out with the swarm index fastest in memory.

    The arrays keep their (S, N, 2) shape; only the strides change. Reductions over robots and
    elementwise maths then run over long contiguous rows instead of rows of 2 or 5 numbers,
    which makes a step 2-3 times faster for a thousand swarms.
    """
    a = np.asarray(a, dtype=float)
    return np.ascontiguousarray(a.T).T


def step_count(duration: float, dt: float) -> int:
    """How many steps of at most `dt` s cover `duration` s; ValueError unless both > 0."""
    if not (duration > 0 and dt > 0):
        raise ValueError(f"duration and dt must be positive, got {duration}, {dt}")
    return max(1, int(np.ceil(duration / dt - 1e-9)))


def _initial_theta(field, pos, gradient: str = "paper") -> np.ndarray:
    values = field.value(pos)
    l_hat, scale = seeking.ascending_and_scale(pos, values, gradient=gradient)
    m_d, _ = seeking.guiding_direction(l_hat, scale=scale)
    return np.arctan2(m_d[..., 1], m_d[..., 0])


def simulate(
    field,
    positions: np.ndarray,
    dynamics: FreeDynamics | UnicycleDynamics,
    duration: float,
    headings: np.ndarray | None = None,
    dt: float = 0.01,
    epsilons: Sequence[float] = (1.0, 2.0),
    tail: float = 0.2,
    record_every: float = 0.1,
    record: Sequence[int] = (),
) -> SimResult:
    """Integrate S swarms for `duration` seconds with fixed-step RK4 of step `dt` seconds.

    positions (S, N, 2) metres; headings (S, N) radians (unicycles only). `epsilons` metres are
    the neighbourhoods of field.source whose crossings are timed (interpolated inside the step by
    a cubic Hermite curve of the centroid, 4th order like RK4). The orbit radius is the mean
    centroid distance over the last `tail` fraction of the run. Centroids are recorded every
    `record_every` seconds, and all robots of the swarms listed in `record`.
    """
    pos = swarm_major(positions)
    if pos.ndim != 3 or pos.shape[-1] != 2:
        raise ValueError(f"positions must have shape (S, N, 2), got {pos.shape}")
    steps = step_count(duration, dt)
    dt = duration / steps
    every = max(1, round(record_every / dt))
    rec = np.asarray(record, dtype=int)
    system = _System(field, dynamics, pos, headings)
    c = seeking.centroid(pos)
    tracker = Tracker(np.asarray(field.source, dtype=float), epsilons, c, system.offsets0,
                      tail_start=duration * (1 - tail))
    state = system.state0
    times, cents, robots = [0.0], [c], [pos[rec]]
    k1, v0 = system.rhs(state)
    turn = system.turn_estimate(dt)
    for n in range(steps):
        state, k1, v1 = _rk4_step(system.rhs, state, k1, dt)
        if turn is not None:  # a sampled filter: updated once a step, held through the next
            k1, v1 = system.feed(turn, state, dt)
        c1 = system.centre(state)
        tracker.update(n * dt, dt, c, c1, v0, v1, system.offsets(state, c1))
        c, v0 = c1, v1
        if (n + 1) % every == 0 or n + 1 == steps:
            times.append((n + 1) * dt)
            cents.append(c1)
            robots.append(system.robots(state, rec))
    return SimResult(
        stats=tracker.result(),
        times=np.array(times),
        centroids=np.stack(cents, axis=1),
        positions=np.stack(robots, axis=1),
        record=rec,
        final_positions=system.robots(state, slice(None)),
        final_headings=state[1] if system.unicycle else None,
    )


class _System:
    """S swarms under one dynamics as RK4 integrates them: a tuple of state arrays (unicycles:
    positions, headings and theta_d; free dynamics: the centroids, the geometry being fixed)
    and its right-hand side."""

    def __init__(self, field, dynamics, pos: np.ndarray, headings: np.ndarray | None) -> None:
        self.field, self.dynamics = field, dynamics
        self.unicycle = isinstance(dynamics, UnicycleDynamics)
        self.offsets0 = pos - seeking.centroid(pos)[:, None, :]
        if self.unicycle:
            if headings is None:
                raise ValueError("unicycle dynamics need headings (S, N)")
            theta = _initial_theta(field, pos, dynamics.gradient)
            alpha = swarm_major(headings)
            if dynamics.heading == "augmented":  # delta_*(0) = delta(0) in (-pi, pi], eq. 9
                alpha = swarm_major(theta[:, None] + wrap_pi(alpha - theta[:, None]))
            self.state0 = (pos, alpha, theta)
            if dynamics.wind is not None:  # the clock the wind is a function of
                self.state0 += (np.zeros(len(pos)),)
        else:
            self.state0 = (seeking.centroid(pos),)
        self.bias = np.zeros(len(pos))  # the feed-forward "estimate", rad/s, held over a step
        self.seen: dict = {}  # L_hat, m_d and valid of the latest right-hand side

    def turn_estimate(self, dt: float) -> feedforward.TurnEstimate | None:
        """The estimate of omega_d over the swarms ("estimate" only), ticking every `dt` s."""
        dyn = self.dynamics
        if not self.unicycle or dyn.feed_forward != "estimate":
            return None
        return feedforward.TurnEstimate(dyn.feed_tau or 2 * dt,
                                        feedforward.default_limit(dyn.k_gamma),
                                        shape=(len(self.offsets0),))

    def feed(self, turn: feedforward.TurnEstimate, state: tuple, dt: float):
        """Update the estimate from m_d at `state` (the step's end, where the right-hand side
        was just evaluated; noise-free readings: full trust where m_d is valid) and return
        the derivative there with the new feed-forward, (k1, centroid velocity)."""
        seen = self.seen
        self.bias = turn.update(seen["m_d"], seen["valid"], dt, np.where(seen["valid"], 1.0, 0))
        return self.rhs(state)

    def rhs(self, s: tuple) -> tuple[tuple, np.ndarray]:
        """(derivatives of the state, centroid velocities (S, 2))."""
        if self.unicycle and self.dynamics.wind is not None:
            vel, omega, omega_d, v_c, tick = _unicycle_rhs(self.field, self.dynamics, *s,
                                                           seen=self.seen)
            return (vel, omega, omega_d, tick), v_c
        if self.unicycle:
            vel, omega, omega_d, v_c = _unicycle_rhs(self.field, self.dynamics, *s,
                                                     bias=self.bias, seen=self.seen)
            return (vel, omega, omega_d), v_c
        v = _free_velocity(self.field, self.dynamics, s[0], self.offsets0)
        return (v,), v

    def centre(self, s: tuple) -> np.ndarray:
        """The centroids (S, 2)."""
        return seeking.centroid(s[0]) if self.unicycle else s[0]

    def offsets(self, s: tuple, centre: np.ndarray) -> np.ndarray | None:
        """The offsets x_i (S, N, 2) from the centroids, None when the geometry is rigid."""
        return s[0] - centre[:, None, :] if self.unicycle else None

    def robots(self, s: tuple, which) -> np.ndarray:
        """Every robot's position of the swarms `which` (an index or a slice), (R, N, 2)."""
        if self.unicycle:
            return s[0][which]
        return s[0][which][:, None, :] + self.offsets0[which]


def _rk4_step(rhs, state: tuple, k1: tuple, h: float) -> tuple[tuple, tuple, np.ndarray]:
    """One classical RK4 step of h seconds from `state`, whose derivative k1 is known; returns
    the new state, its derivative and the centroid velocity there."""
    k2, _ = rhs(tuple(y + 0.5 * h * k for y, k in zip(state, k1, strict=True)))
    k3, _ = rhs(tuple(y + 0.5 * h * k for y, k in zip(state, k2, strict=True)))
    k4, _ = rhs(tuple(y + h * k for y, k in zip(state, k3, strict=True)))
    state = tuple(
        y + (h / 6.0) * (a + 2 * b + 2 * cc + d)
        for y, a, b, cc, d in zip(state, k1, k2, k3, k4, strict=True)
    )
    k1, v1 = rhs(state)
    return state, k1, v1


def simulate_reference(
    field,
    positions: np.ndarray,
    dynamics: FreeDynamics | UnicycleDynamics,
    duration: float,
    headings: np.ndarray | None = None,
    epsilons: Sequence[float] = (1.0, 2.0),
    tail: float = 0.2,
    sample_dt: float = 0.05,
    rtol: float = 1e-3,
    atol: float = 1e-6,
) -> SwarmStats:
    """One swarm (positions (N, 2), headings (N,)) through scipy's solve_ivp (RK45).

    The same right-hand side as `simulate`; epsilon crossings are events located by solve_ivp
    on its dense output; orbit radius and deformation come from the dense output sampled every
    `sample_dt` seconds. rtol/atol default to scipy's (what the paper used). Returns SwarmStats
    for a batch of one.
    """
    from scipy.integrate import solve_ivp

    if getattr(dynamics, "feed_forward", "none") == "estimate":
        raise ValueError("the feed-forward estimate is a sampled filter: no solve_ivp reference")

    pos0 = np.array(positions, dtype=float)[None]
    source = np.asarray(field.source, dtype=float)
    system = _System(field, dynamics, pos0, None if headings is None else
                     np.array(headings, dtype=float)[None])
    shapes = [y.shape for y in system.state0]
    cuts = np.cumsum([int(np.prod(sh)) for sh in shapes])[:-1]

    def unpack(y):
        return tuple(part.reshape(sh) for part, sh in zip(np.split(y, cuts), shapes, strict=True))

    def fun(_t, y):
        return np.concatenate([d.ravel() for d in system.rhs(unpack(y))[0]])

    def centre(y):
        return system.centre(unpack(y))[0]

    y0 = np.concatenate([y.ravel() for y in system.state0])
    sol = solve_ivp(
        fun, (0.0, duration), y0, method="RK45", rtol=rtol, atol=atol,
        events=crossing_events(centre, source, epsilons), dense_output=True,
    )
    if sol.status < 0:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    t = np.linspace(0.0, duration, max(2, int(np.ceil(duration / sample_dt)) + 1))
    ys = sol.sol(t).T
    cents = np.array([centre(y) for y in ys])
    deform = 0.0
    if system.unicycle:
        p = np.array([system.robots(unpack(y), 0) for y in ys])
        deform = np.max(np.linalg.norm(p - cents[:, None, :] - system.offsets0[0], axis=-1))
    return stats_from_events(
        source, epsilons, t, cents, sol.t_events, deform, tail_start=duration * (1 - tail)
    )
