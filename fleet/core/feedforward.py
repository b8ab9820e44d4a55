"""Feed-forward of the guiding direction's own turn: omega_i = -k_gamma delta_i + A (paper eq. 13).

The paper's law sets A_i = 0 and pays for it near the source: there m_d turns fast (omega_d,
Lemma 3.3) and every heading lags it by about omega_d / k_gamma, so the swarm circles wide. Its
closing section names the cure: A_i ~ omega_d. The station cannot compute omega_d (it needs the
field's gradient at every vehicle); it can watch m_d turn. `TurnEstimate` does that, for one
swarm or many at once (any leading shape):

1. finite difference: the angle m_d turned since the previous tick, wrapped into (-pi, pi],
   over the tick's duration (a tick without a valid m_d keeps the estimate and restarts the
   difference at the next valid one);
2. filter: a first-order low-pass with time constant `tau` seconds (default two control
   ticks: it takes out the tick-to-tick jitter of the readings and lags omega_d by only tau);
3. saturation at +-`limit` rad/s (default k_gamma pi / 2: what the law itself commands for a
   heading error of a right angle; omega_d exceeds it only within a few metres of the peak,
   where the direction of L_hat is least sure);
4. fade: the estimate times a trust in [0, 1] that the caller derives from how far |L_hat|
   stands above what noise alone would give (`trust`): 0 below FADE[0] times the noise level,
   1 above FADE[1] times it, linear between. A direction made of noise turns at random; its
   turn rate is not fed forward.

"exact" (fleet sim only) feeds the analytic omega_d forward instead: the upper bound of what an
estimate can give. The station, fleet sim ("estimate") and replay's recompute all use this
class, through fleet.core.controller and fleet.sim.dynamics.
"""

from __future__ import annotations

import math

import numpy as np

from fleet.angles import wrap_pi
from fleet.core import seeking

MODES = ("none", "estimate", "exact")
FADE = (2.0, 4.0)  # |L_hat| over its noise level: no trust below the first, full above the second


def default_limit(k_gamma: float) -> float:
    """The saturation of the estimate, rad/s: k_gamma pi / 2."""
    return float(k_gamma) * math.pi / 2


def noise_level(noise_std: float, positions: np.ndarray, gradient: str = "paper",
                wind: np.ndarray | None = None) -> np.ndarray:
    """The size |L_hat| takes from reading noise alone: sigma_noise sqrt(sum |x_i|^2) / (N D^2)
    for independent reading errors of std `noise_std` at positions (..., N, 2) metres -> (...).
    With another gradient (fleet.core.seeking.reading_weights; `wind` (..., 2) m/s the axis of
    "crosswind"), sqrt(sum |a_i|^2) in place of the paper's sqrt(sum |x_i|^2) / (N D^2): L_hat
    is linear in the readings either way.
    """
    positions = np.asarray(positions, dtype=float)
    if gradient != "paper":
        a = seeking.reading_weights(positions, gradient=gradient, wind=wind)
        total = np.sqrt(np.einsum("...ni,...ni->...", a, a))
        return np.where(total > 0, noise_std * total, np.inf)
    x = positions - positions.mean(axis=-2, keepdims=True)
    r2 = np.einsum("...ni,...ni->...n", x, x)
    d2 = np.max(r2, axis=-1)
    n = positions.shape[-2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(d2 > 0, noise_std * np.sqrt(r2.sum(axis=-1)) / (n * d2), np.inf)


def trust(l_hat: np.ndarray, noise: np.ndarray | float, valid: np.ndarray | bool) -> np.ndarray:
    """How much of the estimate to feed forward, in [0, 1] (...): 0 where m_d is not valid,
    else the fade of |L_hat| (..., 2) against the noise level `noise` (0: no noise, full
    trust)."""
    norm = np.linalg.norm(np.asarray(l_hat, dtype=float), axis=-1)
    noise = np.asarray(noise, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        snr = np.where(noise > 0, norm / noise, np.inf)
    fade = np.clip((snr - FADE[0]) / (FADE[1] - FADE[0]), 0.0, 1.0)
    return np.where(np.asarray(valid, dtype=bool), fade, 0.0)


class TurnEstimate:
    """The estimate A ~ omega_d of one swarm or of many (shape `shape`), tick by tick."""

    def __init__(self, tau: float, limit: float, shape: tuple[int, ...] = ()) -> None:
        if not (tau > 0 and limit > 0):
            raise ValueError(f"tau and limit must be positive, got {tau}, {limit}")
        self.tau, self.limit = float(tau), float(limit)
        self.value = np.zeros(shape)  # the filtered turn rate of m_d, rad/s
        self._angle = np.full(shape, np.nan)  # angle of the previous valid m_d, rad

    def update(self, m_d: np.ndarray, valid: np.ndarray | bool, dt: float,
               weight: np.ndarray | float = 1.0) -> np.ndarray:
        """Take the guiding direction m_d (..., 2) of a tick `dt` seconds after the previous
        one (valid (...): m_d is a direction of this tick, not held) and return the
        feed-forward A (...) rad/s: the estimate, saturated, times `weight` (the trust)."""
        angle = np.arctan2(m_d[..., 1], m_d[..., 0])
        valid = np.asarray(valid, dtype=bool) & np.isfinite(angle)
        known = valid & np.isfinite(self._angle)
        if dt > 0:
            with np.errstate(invalid="ignore"):
                rate = np.asarray(wrap_pi(angle - np.where(known, self._angle, angle))) / dt
            alpha = dt / (self.tau + dt)
            self.value = np.where(known, self.value + alpha * (rate - self.value), self.value)
            self.value = np.clip(self.value, -self.limit, self.limit)
        self._angle = np.where(valid, angle, np.nan)
        return self.value * np.asarray(weight, dtype=float)
