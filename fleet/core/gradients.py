"""How L_hat is formed from the readings beyond the paper's eq. 4 ([control] gradient).

Eq. 4, L_hat = 1/(N D^2) sum_i sigma(r_i) x_i, reads C g / (N D^2) plus a curvature term for a
field of gradient g and Hessian H around the swarm (C = sum x_i x_i^T). Each option here gives
the weights a_i with L_hat = sum_i sigma(r_i) a_i (fleet.core.seeking.reading_weights scales
them by 1/(N D^2)), all summing to 0 over the robots, so a common offset of the readings
changes nothing:

- "paper": a_i = x_i, eq. 4;
- "curvature": less the curvature term of an isotropic Hessian (`curvature_weights`; four
  robots or more);
- "crosswind": less the curvature term of a Hessian across the wind (`curvature_weights` with
  `across`, the unit vector across the swarm's wind estimate, `crosswind_axis`). A Gaussian
  plume (fleet.core.plume) falls off across the wind over its width s_y, tens of metres near
  the source, and along it over the distance flown: a swarm as wide as the plume sees its
  crosswind curvature through eq. 4's third moments as strongly as its slope upwind, which
  can turn L_hat by tens of degrees, at times away from the source. With the curvature fitted
  across the wind (four unknowns, four robots or more), L_hat is C g again. In a calm (or
  before the station has a wind estimate) there is no axis and it is eq. 4, and so it is
  wherever no wind is known: replay's recompute of an older tlog without tick records, and
  fleet sim's free dynamics, which fly no wind;
- "whitened": eq. 4 with the formation's shape taken out (`whitened_offsets`), so L_hat lies
  along g and not toward the formation's long axis;
- "whitened-curvature": both, the isotropic curvature term taken out and the rest whitened,
  so L_hat lies along g and does not vanish short of the source (a formation split in two
  groups orbiting either side of the source is where eq. 4's third moments park a swarm;
  whitened alone stretches them across the thin formation's line).

Pure numpy, vectorised over any leading shape.
"""

from __future__ import annotations

import numpy as np

GRADIENTS = ("paper", "curvature", "crosswind", "whitened", "whitened-curvature")
# the options that fit a curvature: four unknowns (a level, g and h), so four robots or more
FITTED = ("curvature", "crosswind", "whitened-curvature")
CURVATURE_RIDGE = 1e-3  # of sum q_i^2: how far the curvature fit may lean on a near-circle
WHITEN_RIDGE = 0.05  # of trace C: how far the whitening may stretch a thin formation
CALM = 0.5  # m/s: a wind estimate below it sets no crosswind axis


def crosswind_axis(wind: np.ndarray | None) -> np.ndarray:
    """The unit vector across the wind (..., 2), the wind (east, north) m/s turned a quarter
    left; 0 where the wind is under CALM or not known (either component not finite, or None:
    a (2,) zero)."""
    if wind is None:
        return np.zeros(2)
    w = np.asarray(wind, dtype=float)
    w = np.where(np.all(np.isfinite(w), axis=-1, keepdims=True), w, 0.0)
    speed = np.linalg.norm(w, axis=-1)
    unit = np.where(speed > CALM, 1.0 / np.where(speed > CALM, speed, 1.0), 0.0)
    return np.stack([-w[..., 1], w[..., 0]], axis=-1) * unit[..., None]


def moments(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C_xx, C_xy, C_yy) (...) m^2: the entries of C = sum_i x_i x_i^T for the offsets x_i
    (..., N, 2) metres, the formation's second moments."""
    return (np.einsum("...n,...n->...", x[..., 0], x[..., 0]),
            np.einsum("...n,...n->...", x[..., 0], x[..., 1]),
            np.einsum("...n,...n->...", x[..., 1], x[..., 1]))


def offsets_weights(x: np.ndarray, weights: np.ndarray | None, gradient: str,
                    wind: np.ndarray | None = None) -> np.ndarray:
    """a_i (..., N, 2) of `gradient` for the offsets x_i (..., N, 2) metres (absent robots'
    0), before the 1/(N D^2) of eq. 4; `weights` (..., N) of 0 and 1 or None for all robots;
    `wind` (..., 2) m/s the swarm's wind estimate (the crosswind axis; None: not known)."""
    if gradient not in GRADIENTS:
        raise ValueError(f"gradient must be one of {GRADIENTS}, got {gradient!r}")
    if gradient == "whitened":
        return whitened_offsets(x)
    if gradient == "whitened-curvature":
        return whitened_offsets(x, x - curvature_weights(x, weights))
    if gradient == "curvature":
        return x - curvature_weights(x, weights)
    if gradient == "crosswind":
        return x - curvature_weights(x, weights, crosswind_axis(wind))
    return x


def whitened_offsets(x: np.ndarray, v: np.ndarray | None = None) -> np.ndarray:
    """The offsets x_i (..., N, 2) whitened by the formation's shape: s (C + r I)^-1 x_i with
    C = sum x_i x_i^T, r = WHITEN_RIDGE tr C and s = tr C / 2 + r; with `v` (..., N, 2), the
    weights v_i whitened by the same formation's shape, s (C + r I)^-1 v_i.

    Eq. 4 reads C g / (N D^2) for a field of gradient g near the swarm: its direction leans
    from g toward the formation's long axis, by up to tens of degrees for an elongated swarm
    (a wind that shears the formation as it turns in makes one), and the swarm flies a curve.
    Whitened, L_hat reads s (C + r I)^-1 C g / (N D^2), along g up to the ridge r; for a round
    formation (C = c I) it is eq. 4 exactly. The ridge bounds the stretch across a thin
    formation to (1 + r) / r, about 21: a collinear swarm, which sees nothing across its
    line, stays as eq. 4 has it. Absent robots' offsets are 0 already (`_offsets`).

    Whitening takes out the lean, not eq. 4's curvature term: whitening x_i - p w_i (the
    weights with it taken out, `curvature_weights`) gives s (C + r I)^-1 C g, that is g,
    where eq. 4 would park the swarm (gradient "whitened-curvature")."""
    v = x if v is None else v
    c_xx, c_xy, c_yy = moments(x)
    trace = c_xx + c_yy
    ridge = WHITEN_RIDGE * trace
    a, b, c = c_xx + ridge, c_xy, c_yy + ridge
    det = a * c - b * b
    s = np.where(det > 0, (0.5 * trace + ridge) / np.where(det > 0, det, 1.0), 0.0)
    return np.stack([(c[..., None] * v[..., 0] - b[..., None] * v[..., 1]),
                     (a[..., None] * v[..., 1] - b[..., None] * v[..., 0])], axis=-1
                    ) * s[..., None, None]


def curvature_weights(x: np.ndarray, weights: np.ndarray | None = None,
                      across: np.ndarray | None = None) -> np.ndarray:
    """The part of x_i (..., N, 2) that carries the field's curvature into L_hat.

    Around the centroid sigma(r_i) = s + g . x_i + x_i^T H x_i / 2 + ...; eq. 4 reads
    C g / (N D^2) (C = sum x_i x_i^T) plus sum_i x_i (x_i^T H x_i) / (2 N D^2), which does not
    vanish at the source unless the formation is symmetric: the swarm parks where the two
    cancel (the README measures it). With H = h I the second sum is h p / 2, p = sum q_i x_i,
    q_i = |x_i|^2 - mean |x|^2: fitting sigma_i = s + g . x_i + c q_i by least squares
    (four unknowns; N >= 4) and keeping C g takes it out. In closed form C g = sum_i sigma_i
    (x_i - p w_i) with w_i = u_i / sum_j u_j^2, u_i = q_i - p^T C^-1 x_i: this returns
    p w_i (..., N, 2). Where the q_i are a linear function of the x_i (robots on one circle,
    fewer than four) the curvature cannot be told from the gradient; a ridge of
    CURVATURE_RIDGE sum q_i^2 added to sum u_j^2 fades the correction out smoothly on the way
    there, and shrinks it by sum u^2 / (sum u^2 + ridge) elsewhere. It is 0 on a circle and
    under four robots (eq. 4 as it is), and where C is singular (a collinear swarm, for which
    eq. 4 itself sees the field only along the line).

    With `across` (..., 2), a unit vector (or 0), the Hessian is taken as h n n^T instead: the
    field curves across n only, q_i = (n . x_i)^2 - its mean, and the same closed form holds
    (a Gaussian plume curves across the wind and barely along it). across = 0 takes nothing
    out (eq. 4 as it is).
    """
    w = np.ones(x.shape[:-1]) if weights is None else (np.asarray(weights) > 0) * 1.0
    n = np.sum(w, axis=-1)
    if across is None:
        r2 = np.einsum("...ni,...ni->...n", x, x)
    else:
        r2 = np.square(np.einsum("...ni,...i->...n", x, np.asarray(across, dtype=float)))
    mean = np.einsum("...n,...n->...", w, r2) / np.where(n > 0, n, 1.0)
    q = (r2 - mean[..., None]) * w
    c_xx, c_xy, c_yy = moments(x)
    det = c_xx * c_yy - c_xy * c_xy
    p = np.einsum("...n,...ni->...i", q, x)
    ok = det > 1e-12 * np.square(c_xx + c_yy)
    inv = 1.0 / np.where(ok, det, 1.0)
    cp = np.stack([(c_yy * p[..., 0] - c_xy * p[..., 1]) * inv,
                   (c_xx * p[..., 1] - c_xy * p[..., 0]) * inv], axis=-1)  # C^-1 p
    u = q - np.einsum("...ni,...i->...n", x, cp) * w
    s = np.einsum("...n,...n->...", u, u)
    big_q = np.einsum("...n,...n->...", q, q)
    ok = ok & (n >= 4) & (s > 0)
    scale = np.where(ok, 1.0 / np.where(ok, s + CURVATURE_RIDGE * big_q, 1.0), 0.0)
    return p[..., None, :] * (u * scale[..., None])[..., None]
