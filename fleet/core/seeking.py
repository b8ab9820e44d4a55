"""The source-seeking control law of the paper, section 2 and 3, vectorised.

Every function takes positions of shape (..., N, 2) in metres ENU (any number of leading batch
dimensions: one swarm, or many swarms in the simulator) and works without Python loops over
robots. Headings are the paper's angle alpha, counter-clockwise from East, in radians.

Edge cases are defined, never NaN:
- N = 1 or all robots at one point (D = 0): L_hat = L = 0 and the degeneracy measure is 0.
- N = 2 or a collinear swarm: L_hat is the formula's value (it only sees the field along the line);
  `degeneracy` returns 0 so the caller can warn.
- |L_hat| <= tol (at the source, or symmetric readings): `guiding_direction` returns the fallback
  (the previous guiding direction) and flags it as not valid.
"""

from __future__ import annotations

import numpy as np

from fleet.angles import wrap_pi
from fleet.core.gradients import GRADIENTS as GRADIENTS  # how L_hat may be formed
from fleet.core.gradients import moments, offsets_weights


def centroid(positions: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """r_c = 1/N sum r_i. positions (..., N, 2) metres -> (..., 2) metres. With `weights`
    (..., N) of 0 and 1, the centroid of the robots weighted 1 (NaN where there is none)."""
    if weights is None:
        return np.mean(positions, axis=-2)
    n = np.sum(weights, axis=-1)
    total = np.einsum("...n,...ni->...i", weights, positions)
    return total / np.where(n > 0, n, np.nan)[..., None]


def _offsets(positions: np.ndarray, weights: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """x_i = r_i - r_c (..., N, 2) and D = max |x_i| (...), over the robots of `weights`.

    A spread below 1e-9 of the coordinates' magnitude is rounding noise, not a geometry: D is
    set to 0 there, so the swarm counts as collapsed to a point.
    """
    return _offsets_about(positions, centroid(positions, weights), weights)


def _offsets_about(positions: np.ndarray, rc: np.ndarray, weights: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """`_offsets` about the centroid `rc` (..., 2) already worked out."""
    x = positions - rc[..., None, :]
    if weights is not None:
        x = np.where(weights[..., None] > 0, np.nan_to_num(x), 0.0)
    d = np.sqrt(np.max(np.einsum("...i,...i->...", x, x), axis=-1))
    scale = np.maximum(1.0, np.max(np.abs(positions), axis=(-2, -1)))
    return x, np.where(d > 1e-9 * scale, d, 0.0)


def _scale(n, d: np.ndarray) -> np.ndarray:
    """1/(N D^2), 0 where D = 0 so a swarm collapsed to a point gives L = 0, not NaN."""
    d = np.asarray(d, dtype=float)
    safe = np.where(d > 0, d, 1.0)
    return np.where(d > 0, 1.0 / (n * safe * safe), 0.0)


def ascending_direction(positions: np.ndarray, values: np.ndarray,
                        weights: np.ndarray | None = None, gradient: str = "paper",
                        wind: np.ndarray | None = None) -> np.ndarray:
    """L_hat(r_c, X) = 1/(N D^2) sum_i sigma(r_i) (r_i - r_c)   (paper eq. 4).

    positions: (..., N, 2) metres ENU; values: (..., N) the readings sigma(r_i).
    weights: (..., N) of 0 and 1, or None for all: the robots in the sums (the others are
    absent: N, r_c and D are those of the robots weighted 1). gradient: "paper" (eq. 4) or
    another of fleet.core.gradients.GRADIENTS (`reading_weights`); wind (..., 2) m/s: the
    swarm's wind estimate, the axis of gradient "crosswind" (None: not known).
    Returns (..., 2), field units per metre.
    """
    vectors, factor = _basis(positions, weights, gradient, wind=wind)
    return _along(vectors, factor, values, weights)


def ascending_and_scale(positions: np.ndarray, values: np.ndarray,
                        weights: np.ndarray | None = None, gradient: str = "paper",
                        offsets=None, wind: np.ndarray | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(ascending_direction, reading_scale) of the same readings, the geometry (and the
    curvature fit) worked out once for both: what every tick of the law needs. `offsets`:
    `_offsets(positions, weights)` if known; wind as for ascending_direction."""
    vectors, factor = _basis(positions, weights, gradient, offsets, wind)
    return (_along(vectors, factor, values, weights),
            _spread(vectors, factor, values))


def _basis(positions, weights, gradient: str, offsets=None, wind=None
           ) -> tuple[np.ndarray, np.ndarray]:
    """(vectors (..., N, 2), factor (...)) with L_hat = factor sum_i sigma(r_i) vectors_i:
    the offsets x_i and 1/(N D^2) for eq. 4; the weights a_i (`reading_weights`) and 1 for
    the curvature term taken out. `offsets`: `_offsets(positions, weights)` if known."""
    positions = np.asarray(positions, dtype=float)
    x, d = _offsets(positions, weights) if offsets is None else offsets
    n = positions.shape[-2] if weights is None else np.sum(weights, axis=-1)
    if gradient == "paper":
        return x, _scale(n, d)
    return _weights(x, d, n, weights, gradient, wind), np.ones(np.shape(d))


def _along(vectors, factor, values, weights) -> np.ndarray:
    """factor sum_i sigma(r_i) vectors_i (..., 2), the readings taken about their mean: the
    vectors sum to 0, so this changes nothing mathematically, but it removes the cancellation
    of sigma(r_c) sum x_i that would otherwise dominate for small D."""
    values = np.asarray(values, dtype=float)
    if weights is None:
        centred = values - np.mean(values, axis=-1, keepdims=True)
    else:
        n = np.sum(weights, axis=-1)
        mean = np.einsum("...n,...n->...", weights, values) / np.where(n > 0, n, 1.0)
        centred = np.where(weights > 0, values - mean[..., None], 0.0)
    return np.einsum("...n,...ni->...i", centred, vectors) * factor[..., None]


def _spread(vectors, factor, values) -> np.ndarray:
    """factor sum_i |sigma(r_i)| |vectors_i| (...): reading_scale."""
    norms = np.sqrt(np.einsum("...i,...i->...", vectors, vectors))  # np.linalg.norm's sum
    s = np.einsum("...n,...n->...", np.abs(np.asarray(values, dtype=float)), norms)
    return s * factor


def exact_ascending_direction(positions: np.ndarray, grad_centroid: np.ndarray) -> np.ndarray:
    """L(r_c, X) = 1/(N D^2) sum_i (grad sigma(r_c) . x_i) x_i   (Prop. 2.3).

    positions: (..., N, 2) metres; grad_centroid: (..., 2) the gradient at the centroid.
    Returns (..., 2). For robots evenly spaced on a circle this is grad sigma / 2 (Remark 2.4).
    """
    positions = np.asarray(positions, dtype=float)
    x, d = _offsets(positions)
    proj = np.einsum("...ni,...i->...n", x, np.asarray(grad_centroid, dtype=float))
    s = np.einsum("...n,...ni->...i", proj, x)
    return s * _scale(positions.shape[-2], d)[..., None]


def reading_scale(positions: np.ndarray, values: np.ndarray,
                  weights: np.ndarray | None = None, gradient: str = "paper",
                  wind: np.ndarray | None = None) -> np.ndarray:
    """1/(N D^2) sum_i |sigma(r_i)| |x_i|: the size L_hat would have if every reading pulled
    the same way; |L_hat| far below it means the readings cancel. (..., N, 2), (..., N) -> (...).
    `weights`, `gradient` and `wind` as for ascending_direction (|a_i| in place of
    |x_i| / (N D^2))."""
    vectors, factor = _basis(positions, weights, gradient, wind=wind)
    return _spread(vectors, factor, values)


def guiding_direction(
    l_hat: np.ndarray,
    fallback: np.ndarray | None = None,
    tol: float = 1e-12,
    scale: np.ndarray | float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """m_d = L / |L|   (paper eq. 7 with L_hat, eq. 11).

    l_hat: (..., 2). The direction is undefined where |L| <= tol * scale (`scale` from
    `reading_scale`, so the test is relative and a weak field far from the source still
    steers; without it `tol` is absolute). There `fallback` (..., 2) (the previous m_d) is
    returned, or East (1, 0) if none is given.
    Returns (m_d (..., 2) unit vectors, valid (...) bool: False where the fallback was used).
    """
    l_hat = np.asarray(l_hat, dtype=float)
    norm = np.linalg.norm(l_hat, axis=-1)
    threshold = tol if scale is None else tol * np.asarray(scale, dtype=float)
    valid = (norm > threshold) & (norm > 0)
    if fallback is None:
        fallback = np.broadcast_to(np.array([1.0, 0.0]), l_hat.shape)
    m_d = np.where(valid[..., None], l_hat / np.where(valid, norm, 1.0)[..., None], fallback)
    return m_d, valid


def heading_error(alpha: np.ndarray, m_d: np.ndarray) -> np.ndarray:
    """delta_i: the directed angle from m_d to m_i = (cos alpha_i, sin alpha_i), in (-pi, pi].

    alpha: (..., N) radians; m_d: (..., 2). Positive delta means the robot points
    counter-clockwise of m_d, so omega = -k delta turns it clockwise, back toward m_d.
    """
    theta_d = np.arctan2(m_d[..., 1], m_d[..., 0])
    return np.asarray(wrap_pi(np.asarray(alpha, dtype=float) - theta_d[..., None]))


def turn_rate(delta: np.ndarray, k_gamma: float, max_rate: float | None = None,
              feed: np.ndarray | float = 0.0) -> np.ndarray:
    """omega_i = -k_gamma delta_i + feed (rad/s, counter-clockwise; `feed` the feed-forward
    A of eq. 13, broadcast over the last axis of delta), saturated at +-max_rate rad/s."""
    omega = -float(k_gamma) * np.asarray(delta, dtype=float)
    if np.any(feed):
        omega = omega + np.asarray(feed, dtype=float)[..., None]
    if max_rate is not None and np.isfinite(max_rate):
        omega = np.clip(omega, -max_rate, max_rate)
    return omega


def unicycle_velocity(alpha: np.ndarray, speed: float) -> np.ndarray:
    """r_dot_i = u_r (cos alpha_i, sin alpha_i)   (paper eq. 2).

    alpha (..., N) radians, speed m/s -> (..., N, 2) m/s.
    """
    alpha = np.asarray(alpha, dtype=float)
    return float(speed) * np.stack([np.cos(alpha), np.sin(alpha)], axis=-1)


def degeneracy(positions: np.ndarray) -> np.ndarray:
    """How far the geometry is from degenerate: s_min(X) / (sqrt(N) D), in [0, 1/sqrt(2)].

    X is the (N, 2) matrix of offsets. 0 means the robots are collinear (or N < 2, or D = 0);
    robots evenly spaced on a circle give 1/sqrt(2). Returns (...).
    """
    positions = np.asarray(positions, dtype=float)
    return _degeneracy(*_offsets(positions), positions.shape[-2])


def _degeneracy(x: np.ndarray, d: np.ndarray, n: int) -> np.ndarray:
    """`degeneracy` of the offsets x (..., N, 2) and their D (...)."""
    if n < 2:
        return np.zeros(d.shape)
    # Smallest eigenvalue of the 2x2 Gram matrix X^T X, in closed form (no per-swarm SVD loop).
    a, b, c = moments(x)
    lam_min = 0.5 * (a + c) - np.sqrt(0.25 * (a - c) ** 2 + b**2)
    s_min = np.sqrt(np.clip(lam_min, 0.0, None))
    denom = np.sqrt(n) * d
    return np.where(denom > 0, s_min / np.where(denom > 0, denom, 1.0), 0.0)


def step_command(
    positions: np.ndarray,
    headings: np.ndarray,
    values: np.ndarray,
    k_gamma: float,
    max_rate: float | None = None,
    previous_m_d: np.ndarray | None = None,
    gradient: str = "paper",
    offsets=None,
    wind: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One tick of the unicycle controller (Theorem 3.5 with m_hat_d, eq. 11).

    positions (..., N, 2) metres, headings (..., N) rad, values (..., N) readings; gradient
    and wind as for ascending_direction; offsets: `_offsets(positions)` if known.
    Returns (l_hat (..., 2), m_d (..., 2), valid (...), delta (..., N), omega (..., N) rad/s).
    """
    l_hat, scale = ascending_and_scale(positions, values, gradient=gradient, offsets=offsets,
                                       wind=wind)
    m_d, valid = guiding_direction(l_hat, previous_m_d, scale=scale)
    delta = heading_error(headings, m_d)
    return l_hat, m_d, valid, delta, turn_rate(delta, k_gamma, max_rate)


def swarm_step(
    positions: np.ndarray,
    headings: np.ndarray,
    values: np.ndarray,
    k_gamma: float,
    max_rate: float | None = None,
    previous_m_d: np.ndarray | None = None,
    gradient: str = "paper",
    wind: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """`step_command` with the centroid and the `degeneracy` of the same robots, their offsets
    worked out once for all three (what a tick of the station's controller needs), the same
    numbers as the three calls.

    Returns (centroid (..., 2), degeneracy (...), l_hat, m_d, valid, delta, omega).
    """
    positions = np.asarray(positions, dtype=float)
    rc = centroid(positions)
    offsets = _offsets_about(positions, rc)
    degen = _degeneracy(*offsets, positions.shape[-2])
    return rc, degen, *step_command(positions, headings, values, k_gamma, max_rate,
                                    previous_m_d, gradient, offsets, wind)


def reading_weights(positions: np.ndarray, weights: np.ndarray | None = None,
                    gradient: str = "paper", wind: np.ndarray | None = None) -> np.ndarray:
    """a_i (..., N, 2), the weight of each reading in L_hat = sum_i sigma(r_i) a_i.

    "paper": a_i = x_i / (N D^2), eq. 4. "curvature": the same less the curvature term
    (fleet.core.gradients.curvature_weights), so that L_hat is the paper's exact L (Prop.
    2.3), up to the ridge, wherever the field is a quadratic with an isotropic Hessian around
    the swarm; "crosswind" where its Hessian is across the `wind` (..., 2) m/s; "whitened"
    (fleet.core.gradients.whitened_offsets). All sum to 0 over the robots, so a common offset
    of the readings changes nothing. `weights` as for ascending_direction (absent robots
    weigh 0).
    """
    positions = np.asarray(positions, dtype=float)
    x, d = _offsets(positions, weights)
    n = positions.shape[-2] if weights is None else np.sum(weights, axis=-1)
    return _weights(x, d, n, weights, gradient, wind)


def _weights(x, d, n, weights, gradient: str, wind=None) -> np.ndarray:
    return offsets_weights(x, weights, gradient, wind) * _scale(n, d)[..., None, None]
