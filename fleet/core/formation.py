"""Who is in the swarm's sums, and how a vehicle outside the formation flies back into it.

The estimate L_hat is only as good as the formation is compact: |L_hat - L| <= M D (Prop. 2.3),
so one vehicle far from the others (back from a long drop-out, or a late joiner) spoils the
direction of all of them. A vehicle that (re)joins therefore first flies back and enters the
sums only once it is inside the formation:

    members: the vehicles in the sums; r_c their centroid, D = max |r_i - r_c| their spread;
    inside:  |r_j - r_c| <= R = D + 2 u_r / k_gamma.

2 u_r / k_gamma is twice the turn radius of the law at a heading error of one radian (u_r /
k_gamma, the paper's deformation scale, Cor. A.2): room for a vehicle that closes from behind
to settle onto the formation's heading without pulling D far past the members' own spread.
With fewer than three members there is no formation to protect (nor a swarm that can seek):
every candidate is let in at once.

Flying back is the same law toward another direction: the candidate turns toward r_c,
omega = -k_gamma delta with delta the angle from (r_c - r_j) to its heading.

Everything here is vectorised over vehicles and does no I/O.
"""

from __future__ import annotations

import numpy as np

from fleet.core import seeking

MIN_MEMBERS = 3  # fewer members than this: every candidate joins at once


def rejoin_radius(members: np.ndarray, margin: float) -> float:
    """R = D + margin (metres): the members' spread D (members (M, 2) metres ENU, M >= 1) plus
    `margin` = 2 u_r / k_gamma metres."""
    centre = seeking.centroid(members)
    return float(np.max(np.linalg.norm(members - centre, axis=1))) + margin


def inside(members: np.ndarray, candidates: np.ndarray, margin: float) -> np.ndarray:
    """Which candidates (K, 2) metres may enter the sums of the members (M, 2): all of them
    when there are fewer than MIN_MEMBERS members, else those within rejoin_radius of the
    members' centroid. Returns (K,) bool."""
    candidates = np.asarray(candidates, dtype=float).reshape(-1, 2)
    if len(members) < MIN_MEMBERS:
        return np.ones(len(candidates), dtype=bool)
    centre = seeking.centroid(members)
    distance = np.linalg.norm(candidates - centre, axis=1)
    return distance <= rejoin_radius(members, margin)


def inside_all(positions: np.ndarray, members: np.ndarray, margin: float) -> np.ndarray:
    """`inside` for many swarms at once: positions (S, N, 2) metres, members (S, N) bool; which
    robots (S, N) are within the rejoin radius of their swarm's members (all of a swarm with
    fewer than MIN_MEMBERS members)."""
    weights = members.astype(float)
    centre = seeking.centroid(positions, weights)
    distance = np.linalg.norm(positions - np.nan_to_num(centre)[:, None, :], axis=-1)
    spread = np.max(np.where(members, distance, 0.0), axis=-1)
    few = members.sum(axis=-1) < MIN_MEMBERS
    return (distance <= (spread + margin)[:, None]) | few[:, None]


def toward(positions: np.ndarray, headings: np.ndarray, target: np.ndarray, k_gamma: float,
           max_rate: float | None = None) -> np.ndarray:
    """Turn rates (K,) rad/s that steer vehicles at positions (K, 2) metres with headings (K,)
    rad toward the point `target` (2,) metres: omega = -k_gamma delta, delta the angle from
    (target - r_j) to the heading, saturated at max_rate rad/s."""
    to_target = np.asarray(target, dtype=float) - np.asarray(positions, dtype=float)
    # Each vehicle its own "swarm" of one: headings (K, 1) against directions (K, 2).
    delta = seeking.heading_error(np.asarray(headings, dtype=float)[:, None], _unit(to_target))
    return seeking.turn_rate(delta[:, 0], k_gamma, max_rate)


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(norm > 0, v / np.where(norm > 0, norm, 1.0), np.array([1.0, 0.0]))
