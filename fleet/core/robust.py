"""A noise-robust L_hat: a Kalman filter of the ascending direction over the control ticks.

With noisy readings sigma_i + n_i (n_i independent, std s), L_hat of one tick carries the
error sum n_i x_i / (N D^2), of total variance r = s^2 sum |x_i|^2 / (N D^2)^2 (its square
root is fleet.core.feedforward.noise_level). Heading noise on L_hat (L_hat turned by an angle
uniform in +-h, as other source-seeking work models a bearing error) adds |L|^2 h^2 / 3.

`LhatFilter` treats L as a random walk and each tick's L_hat as a measurement of it:

- process noise q = (H u_r dt)^2 per tick: the gradient changes at most at H u_r field units
  per metre per second when the swarm flies at u_r m/s through a field whose Hessian is
  bounded by H (the field's hessian_bound), and L is the gradient seen through the geometry;
- measurement noise r as above;
- the update: prior p + q, gain K = (p + q) / (p + q + r), estimate x + K (L_hat - x),
  variance (1 - K)(p + q). The first tick takes L_hat as it is (p starts infinite).

So the horizon is derived, not tuned: in steady state K ~ sqrt(q / r), a time constant of
dt / K = sqrt(r) / (H u_r) seconds: the time the swarm needs to fly to where the gradient has
changed by as much as the noise. Without noise r = 0, K = 1 and the filter is the identity:
the paper's law is unchanged. `snr` (|x| over the estimate's own std sqrt(p)) tells how far
the filtered L_hat stands above noise.

H bounds the Hessian over the whole field (at a Gaussian's peak); far out in the plume the
gradient changes far more slowly, and that filter averages too little to see it. So
`LhatAverage` runs beside it: the exponential average over l / u_r seconds (the time to fly the
field's length scale l, fleet.core.fields.length_scale), whose direction is steady where the
source is many l away. fleet.core.guidance flies the Kalman estimate unless it is untrusted
(snr < FADE[0]) while the average is trusted (snr >= FADE[1]); fleet.core.search reads the
snr of the one flown to decide whether there is a gradient at all (the README's noise table
measures the raw law against this estimate with the search). Everything works on any leading
shape (one swarm, or S swarms).
"""

from __future__ import annotations

import numpy as np

FILTERS = ("none", "kalman")


def measurement_variance(noise_level: np.ndarray | float, l_hat: np.ndarray,
                         heading_noise: float = 0.0) -> np.ndarray:
    """r (...): noise_level^2 (feedforward.noise_level of the readings' std) plus the heading
    noise's |L_hat|^2 h^2 / 3 for an angle error uniform in +-`heading_noise` rad."""
    l2 = np.einsum("...i,...i->...", l_hat, l_hat)
    return np.square(noise_level) + l2 * heading_noise**2 / 3.0


class LhatFilter:
    """The Kalman filter of L_hat for one swarm or many (`shape`), tick by tick."""

    def __init__(self, hessian: float, speed: float, shape: tuple[int, ...] = ()) -> None:
        if not (hessian >= 0 and speed > 0):  # a planar field (H = 0): L never changes
            raise ValueError(f"hessian must be >= 0 and speed > 0, got {hessian}, {speed}")
        self.rate = float(hessian) * float(speed)  # field units per metre per second
        self.value = np.zeros(shape + (2,))  # the filtered L_hat
        self.variance = np.full(shape, np.inf)  # its error's total variance

    def update(self, l_hat: np.ndarray, r: np.ndarray | float, dt: float) -> np.ndarray:
        """Take this tick's L_hat (..., 2), its measurement variance r (...) and the seconds
        `dt` since the previous tick; return the filtered L_hat (..., 2)."""
        prior = self.variance + (self.rate * max(dt, 0.0)) ** 2
        r = np.asarray(r, dtype=float)
        with np.errstate(invalid="ignore", divide="ignore"):
            gain = np.where(np.isinf(prior), 1.0, prior / (prior + r))
        gain = np.where(np.isnan(gain), 1.0, gain)  # prior = r = 0: no noise at all
        l_hat = np.asarray(l_hat, dtype=float)
        self.value = np.where((gain >= 1.0)[..., None], l_hat,
                              self.value + gain[..., None] * (l_hat - self.value))
        with np.errstate(invalid="ignore"):
            self.variance = np.where(gain >= 1.0, r, (1.0 - gain) * prior)
        return self.value

    def snr(self) -> np.ndarray:
        """|filtered L_hat| over its error's std (...): inf without noise, 0 before any tick."""
        return snr(self.value, self.variance)


class LhatAverage:
    """A slow companion of LhatFilter: the exponential average of L_hat over `tau` seconds,
    with the variance of its error tracked the same way (for any leading `shape`)."""

    def __init__(self, tau: float, shape: tuple[int, ...] = ()) -> None:
        if not tau > 0:
            raise ValueError(f"tau must be positive, got {tau}")
        self.tau = float(tau)
        self.value = np.zeros(shape + (2,))
        self.variance = np.full(shape, np.inf)

    def update(self, l_hat: np.ndarray, r: np.ndarray | float, dt: float) -> np.ndarray:
        """As LhatFilter.update, with the gain dt / (tau + dt) (1 on the first tick)."""
        gain = np.where(np.isinf(self.variance), 1.0, dt / (self.tau + dt))
        self.value = self.value + gain[..., None] * (np.asarray(l_hat, dtype=float) - self.value)
        with np.errstate(invalid="ignore"):
            self.variance = np.where(gain >= 1.0, r, (1 - gain) ** 2 * self.variance
                                     + gain**2 * np.asarray(r, dtype=float))
        return self.value

    def snr(self) -> np.ndarray:
        """|average| over its error's std (...)."""
        return snr(self.value, self.variance)


def snr(value: np.ndarray, variance: np.ndarray) -> np.ndarray:
    """|value| (..., 2) over the std sqrt(variance) (...) of its error: inf where there is no
    error and a value, 0 where there is neither."""
    norm = np.linalg.norm(value, axis=-1)
    std = np.sqrt(variance)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(std > 0, norm / np.where(std > 0, std, 1.0),
                        np.where(norm > 0, np.inf, 0.0))
