"""Drop-outs and late joins in the offline simulator, with the station's rejoin rule.

An `Outage` takes robot k of every swarm out of contact from `start` to `end` seconds (end inf:
lost for good; start 0: a late joiner). Out of contact a robot leaves the sums and gets no turn
commands: it flies straight on. Back in contact it either rejoins the sums at once
(rejoin="immediate", the paper's "robots may be added") or flies toward the members' centroid
and enters the sums only once inside the formation (rejoin="gate", what the station does; see
fleet.core.formation), the margin being 2 u_r / k_gamma.

The unicycles follow the wrapped heading error (as the station); the membership of each swarm
is held over each RK4 step and updated after it. The statistics are those of the members'
centroid, the one the station steers and reports. In wind (the dynamics' fleet.sim.wind.SimWind)
every robot moves with the air, the members steer as `dyn.steer` says in the mean wind (as
fleet.sim.dynamics) and a robot flying back steers its heading toward the members' centroid.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fleet.core import formation, seeking
from fleet.errors import FleetError
from fleet.sim.dynamics import SimResult, UnicycleDynamics, step_count, swarm_major
from fleet.sim.stats import Tracker
from fleet.sim.wind import heading_rates, steered

REJOIN = ("gate", "immediate")


@dataclass(frozen=True)
class Outage:
    """Robot `robot` (0-based, in every swarm) out of contact from `start` to `end` seconds."""

    robot: int
    start: float
    end: float = math.inf


def parse_outage(text: str, robots: int, where: str) -> Outage:
    """ROBOT:START[:END] (ROBOT 1-based in 1..robots, seconds, END left out: for good) as an
    Outage; FleetError naming `where` (the flag or key it came from) when it is not one."""
    parts = str(text).split(":")
    try:
        robot, start = int(parts[0]), float(parts[1])
        end = float(parts[2]) if len(parts) > 2 else math.inf
        if len(parts) > 3 or not 1 <= robot <= robots or not 0 <= start < end:
            raise ValueError
    except (IndexError, ValueError):
        raise FleetError(f"{where} {text!r}: expected ROBOT:START[:END] with ROBOT in "
                         f"1..{robots} and 0 <= START < END seconds") from None
    return Outage(robot - 1, start, end)


def contact(outages: Sequence[Outage], t: float, shape: tuple[int, int]) -> np.ndarray:
    """(S, N) bool: which robots are in contact at time t."""
    ok = np.ones(shape, dtype=bool)
    for o in outages:
        if o.start <= t < o.end:
            ok[:, o.robot] = False
    return ok


def _rhs(field, dyn: UnicycleDynamics, members: np.ndarray, joining: np.ndarray):
    """The right-hand side of S swarms with the given membership masks (S, N)."""
    weights = members.astype(float)

    def rhs(state, t: float):
        pos, alpha, last = state
        values = field.value(pos)
        mean = None if dyn.wind is None else np.broadcast_to(dyn.wind.mean(t), (len(pos), 2))
        l_hat, scale = seeking.ascending_and_scale(pos, values, weights, dyn.gradient, wind=mean)
        m_d, valid = seeking.guiding_direction(l_hat, fallback=last, scale=scale)
        m_d = np.where(valid[..., None], m_d, last)
        vel = swarm_major(seeking.unicycle_velocity(alpha, dyn.speed))  # in the air
        angles, good = (alpha, None) if mean is None else steered(dyn, alpha, mean, vel)
        omega = seeking.turn_rate(seeking.heading_error(angles, m_d), dyn.k_gamma, dyn.max_rate)
        if mean is not None:
            omega = heading_rates(dyn, omega, alpha, good)
        centre = seeking.centroid(pos, weights)
        if joining.any():
            target = np.broadcast_to(np.nan_to_num(centre)[:, None, :], pos.shape)
            back = formation.toward(pos[joining], alpha[joining], target[joining], dyn.k_gamma,
                                    dyn.max_rate)
            omega = np.where(joining, 0.0, omega)
            omega[joining] = back
        omega = np.where(members | joining, omega, 0.0)  # out of contact: straight on
        if dyn.wind is not None:
            vel = vel + dyn.wind.at(t, alpha.shape)
        v_c = seeking.centroid(vel, weights)
        # The last guiding direction is held (not integrated) over the step.
        return (vel, omega, np.zeros_like(last)), np.nan_to_num(v_c), m_d
    return rhs


def _membership(pos, members, joining, contact_now, rejoin: str, margin: float):
    """The masks after a step: robots out of contact leave; those back in contact join (at
    once, or flying back until inside the formation)."""
    members = members & contact_now
    joining = joining & contact_now
    new = contact_now & ~members & ~joining
    if rejoin == "immediate":
        return members | new, np.zeros_like(members)
    joining = joining | new
    inside = joining & formation.inside_all(pos, members, margin)
    return members | inside, joining & ~inside


def simulate_outages(field, positions: np.ndarray, headings: np.ndarray,
                     dynamics: UnicycleDynamics, duration: float, outages: Sequence[Outage],
                     rejoin: str = "gate", dt: float = 0.01,
                     epsilons: Sequence[float] = (1.0, 2.0), tail: float = 0.2) -> SimResult:
    """Integrate S unicycle swarms (positions (S, N, 2) metres, headings (S, N) rad) for
    `duration` s with RK4 steps of `dt` s while `outages` take robots out of contact.

    Returns a SimResult of the members' centroids (sampled every 0.1 s); the statistics' d0 is
    that of the robots in contact at the start.
    """
    if rejoin not in REJOIN:
        raise ValueError(f"rejoin must be one of {REJOIN}, got {rejoin!r}")
    pos, alpha = swarm_major(positions), swarm_major(headings)
    steps = step_count(duration, dt)
    dt = duration / steps
    members = contact(outages, 0.0, pos.shape[:2])
    joining = np.zeros_like(members)
    margin = 2.0 * dynamics.speed / dynamics.k_gamma
    c = seeking.centroid(pos, members.astype(float))
    values = field.value(pos)
    wind0 = None if dynamics.wind is None else dynamics.wind.mean(np.zeros(len(pos)))
    last, _ = seeking.guiding_direction(seeking.ascending_direction(
        pos, values, members * 1.0, dynamics.gradient, wind=wind0))
    tracker = Tracker(np.asarray(field.source, dtype=float), epsilons, c, None,
                      tail_start=duration * (1 - tail))
    state, every = (pos, alpha, last), max(1, round(0.1 / dt))
    times, cents = [0.0], [c]
    rhs = _rhs(field, dynamics, members, joining)
    k1, v0, m_d = rhs(state, 0.0)
    for n in range(steps):
        h, t = dt, n * dt
        k2 = rhs(tuple(y + 0.5 * h * k for y, k in zip(state, k1, strict=True)), t + 0.5 * h)[0]
        k3 = rhs(tuple(y + 0.5 * h * k for y, k in zip(state, k2, strict=True)), t + 0.5 * h)[0]
        k4 = rhs(tuple(y + h * k for y, k in zip(state, k3, strict=True)), t + h)[0]
        pos, alpha, _ = (y + (h / 6.0) * (a + 2 * b + 2 * cc + d)
                         for y, a, b, cc, d in zip(state, k1, k2, k3, k4, strict=True))
        state = (pos, alpha, m_d)  # the guiding direction of this step is the last one
        now = contact(outages, (n + 1) * dt, members.shape)
        changed = (now != members | joining).any() or joining.any()
        if changed:
            members, joining = _membership(pos, members, joining, now, rejoin, margin)
            rhs = _rhs(field, dynamics, members, joining)
        k1, v1, m_d = rhs(state, t + h)
        c1 = seeking.centroid(pos, members.astype(float))
        c1 = np.where(np.isfinite(c1), c1, c)
        tracker.update(n * dt, dt, c, c1, v0, v1)
        c, v0 = c1, v1
        if (n + 1) % every == 0 or n + 1 == steps:
            times.append((n + 1) * dt)
            cents.append(c1)
    return SimResult(stats=tracker.result(), times=np.array(times),
                     centroids=np.stack(cents, axis=1), positions=np.zeros((0, 0, 0, 2)),
                     record=np.zeros(0, dtype=int), final_positions=state[0],
                     final_headings=state[1])
