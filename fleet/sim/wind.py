"""Wind in `fleet sim`: the unicycles move through air that moves, steady, turning and gusty.

Each robot's ground velocity is its airspeed along its heading plus the wind where it is:

    w_i(t) = R(turn_rate t) w0 + g_i(t),

a steady wind w0 (m/s ENU) turned by `turn_rate` (rad/s, counter-clockwise positive in the
paper's angles) and a gust g_i of its own. A gust is a deterministic function of time, so that
every integrator (fixed-step RK4, the adaptive one, solve_ivp) integrates the same right-hand
side: the random-frequency form of the fakes' first-order Gauss-Markov gust (fakes.wind),

    g_i(t) = sigma sqrt(2 / K) sum_k (cos(w_ik t + phi_ik), cos(w'_ik t + phi'_ik)),

K = GUST_TERMS terms per component, each robot's frequencies w_ik drawn from the Cauchy law of
scale 1 / tau (the spectral law of exp(-|lag| / tau)) and its phases uniform, all from `seed`: over
the draws its variance is sigma^2 per component and its autocorrelation exp(-|lag| / tau), the
fakes' gust. The swarm's estimate of the wind, by which a robot steering its course judges the
course it makes good (fleet.core.steering.made_good), is the steady turning part, as the
station's smoothed estimate is. Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fleet.core import seeking, steering

GUST_TERMS = 16


@dataclass(frozen=True)
class SimWind:
    """steady: (east, north) m/s. turn_rate: rad/s (CCW). gust: m/s, each component's standard
    deviation; tau: s, its time constant; seed: of its frequencies and phases."""

    steady: tuple[float, float] = (0.0, 0.0)
    turn_rate: float = 0.0
    gust: float = 0.0
    tau: float = 10.0
    seed: int = 0
    _draws: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def calm(self) -> bool:
        return self.steady == (0.0, 0.0) and self.gust == 0.0

    def mean(self, t) -> np.ndarray:
        """(..., 2) m/s: the steady wind turned to time(s) `t` (...) s."""
        t = np.asarray(t, dtype=float)
        a = self.turn_rate * t
        c, s = np.cos(a), np.sin(a)
        e, n = self.steady
        return np.stack([c * e - s * n, s * e + c * n], axis=-1)

    def _gust_terms(self, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(frequencies, phases) (K, *shape, 2) for robots of `shape`, drawn once."""
        if shape not in self._draws:
            rng = np.random.default_rng(self.seed)
            freq = np.abs(rng.standard_cauchy((GUST_TERMS, *shape, 2))) / self.tau
            phase = rng.uniform(0.0, 2 * math.pi, (GUST_TERMS, *shape, 2))
            self._draws[shape] = (freq, phase)
        return self._draws[shape]

    def at(self, t, shape: tuple[int, ...]) -> np.ndarray:
        """(*shape, 2) m/s: each robot's wind at time(s) `t`, broadcast over `shape`'s leading
        axes (t (S,) for S swarms of shape (S, N))."""
        t = np.asarray(t, dtype=float)
        mean = self.mean(t)
        mean = mean.reshape(mean.shape[:-1] + (1,) * (len(shape) - t.ndim) + (2,))
        if self.gust <= 0:
            return np.broadcast_to(mean, (*shape, 2))
        freq, phase = self._gust_terms(shape)
        tt = t.reshape(t.shape + (1,) * (len(shape) - t.ndim))[None, ..., None]
        waves = np.cos(freq * tt + phase)
        return mean + self.gust * math.sqrt(2.0 / GUST_TERMS) * waves.sum(axis=0)


def steered(dyn, alpha: np.ndarray, mean: np.ndarray, air: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """(angles, good): the angles (..., N) rad delta is measured from, under `dyn.steer` (the
    heading, or the course made good in the mean wind), and the velocities made good (..., N, 2)
    m/s, air + `mean` (..., 2) m/s, the swarm's estimate; `air`, the air velocities u_r m(a_i),
    where the caller has them already."""
    if air is None:
        air = seeking.unicycle_velocity(alpha, dyn.speed)
    good = air + mean[..., None, :]
    angles = alpha if dyn.steer == "heading" else np.arctan2(good[..., 1], good[..., 0])
    return angles, good


def heading_rates(dyn, omega: np.ndarray, alpha: np.ndarray, good: np.ndarray) -> np.ndarray:
    """The heading rates (..., N) rad/s that fly the turn rates `omega` of the steered angles:
    `omega` itself steering the heading, else as a course rate (fleet.core.steering)."""
    if dyn.steer == "heading":
        return omega
    return steering.heading_rates(omega.ravel(), alpha.ravel(), good.reshape(-1, 2),
                                  np.full(omega.size, dyn.speed), "course").reshape(omega.shape)


def windy_rhs(dyn, pos, alpha, clock, m_d, seen, l_hat, valid, mean):
    """fleet.sim.dynamics._unicycle_rhs in wind (`dyn` a UnicycleDynamics with a wind): the
    ground velocity u_r m(a_i) + w_i(t); under "course" delta is measured from the course made
    good in the steady turning wind (the swarm's estimate) and the heading turns at the rate
    that flies omega as a course rate (fleet.core.steering). The clock's derivative is 1.
    `mean` (..., 2) m/s: dyn.wind.mean(clock), which the caller's L_hat used already."""
    air = seeking.unicycle_velocity(alpha, dyn.speed)
    vel = air + dyn.wind.at(clock, alpha.shape)
    angles, good = steered(dyn, alpha, mean, air)
    omega = seeking.turn_rate(seeking.heading_error(angles, m_d), dyn.k_gamma, dyn.max_rate)
    omega = heading_rates(dyn, omega, alpha, good)
    if seen is not None:
        seen.update(l_hat=l_hat, m_d=m_d, valid=valid)
    return vel, omega, np.zeros(np.shape(valid)), seeking.centroid(vel), np.ones(np.shape(clock))
