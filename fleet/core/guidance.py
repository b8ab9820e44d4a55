"""From a tick's L_hat to the direction flown, under noise: the filter, the search, the trust.

One implementation for the simulator (S swarms at once, fleet.sim.sampled) and the station's
controller (one swarm, fleet.core.controller): `Guidance.step` takes the tick's readings and
L_hat and returns the guiding direction to fly (fleet.core.robust filters L_hat,
fleet.core.search replaces m_d by a search leg where no gradient stands out of the noise) and
how far the L_hat used stands above its noise (for the feed-forward's fade).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fleet.core import robust, search, seeking
from fleet.core.feedforward import FADE, noise_level


@dataclass(frozen=True)
class GuidanceConfig:
    """noise_std: the readings' noise std (field units). heading_noise: rad, the bound of a
    uniform angle error on L_hat (0: none). filter: "none" or "kalman" (fleet.core.robust).
    search: "none" or "square" (fleet.core.search), with search_after seconds (0: default)
    and search_spacing metres (0: default). hessian: the field's Hessian bound (field units
    per m^2), scale its length scale (metres, fleet.core.fields.length_scale), speed u_r m/s,
    k_gamma 1/s, max_rate the turn-rate limit rad/s (the search's spacing). gradient: how
    L_hat was formed (fleet.core.seeking.GRADIENTS), for its noise and reading scale."""

    noise_std: float = 0.0
    heading_noise: float = 0.0
    filter: str = "none"
    search: str = "none"
    search_after: float = 0.0
    search_spacing: float = 0.0
    hessian: float = 1.0
    scale: float = 10.0
    speed: float = 1.0
    k_gamma: float = 1.0
    max_rate: float = math.inf
    gradient: str = "paper"

    @property
    def plain(self) -> bool:
        """True when this is the paper's law as it is: no filter and no search."""
        return self.filter == "none" and self.search == "none"


@dataclass(frozen=True)
class GuidanceStep:
    """One tick's outcome (shapes (...) per swarm): l_hat (..., 2) the L_hat used (filtered
    or not), m_d (..., 2) the direction to fly, valid: m_d is this tick's guiding direction
    (False: held, or a search leg), searching, noise (...) the std of l_hat's error,
    snr = |l_hat| / noise (fleet.core.robust.snr)."""

    l_hat: np.ndarray
    m_d: np.ndarray
    valid: np.ndarray
    searching: np.ndarray
    noise: np.ndarray
    snr: np.ndarray


class Guidance:
    """The filter and the search of one swarm or of many (`shape`)."""

    def __init__(self, config: GuidanceConfig, shape: tuple[int, ...] = ()) -> None:
        if config.filter not in robust.FILTERS:
            raise ValueError(f"filter must be one of {robust.FILTERS}, got {config.filter!r}")
        if config.search not in search.MODES:
            raise ValueError(f"search must be one of {search.MODES}, got {config.search!r}")
        self.config = config
        kalman = config.filter == "kalman"
        self.filter = robust.LhatFilter(config.hessian, config.speed, shape) if kalman else None
        self.average = (robust.LhatAverage(config.scale / config.speed, shape) if kalman
                        else None)
        self.search = (search.Search(config.speed, config.k_gamma, config.scale,
                                     config.search_after, config.search_spacing, shape,
                                     config.max_rate)
                       if config.search == "square" else None)

    def step(self, positions: np.ndarray, values: np.ndarray, l_hat: np.ndarray, dt: float,
             fallback: np.ndarray, wind: np.ndarray | None = None) -> GuidanceStep:
        """positions (..., N, 2) metres, values (..., N) the readings, l_hat (..., 2) this
        tick's L_hat (from those readings; the simulator may have turned it by its heading
        noise), dt seconds since the previous tick, fallback (..., 2) the previous m_d, wind
        (..., 2) m/s the swarm's wind estimate (gradient "crosswind"; None: not known)."""
        cfg = self.config
        noise = (noise_level(cfg.noise_std, positions, cfg.gradient, wind) if cfg.noise_std > 0
                 else 0.0)
        if self.filter is not None:
            seen = np.where(np.isfinite(self.filter.variance)[..., None], self.filter.value, l_hat)
            r = robust.measurement_variance(noise, seen, cfg.heading_noise)
            fast = self.filter.update(l_hat, r, dt)
            slow = self.average.update(l_hat, r, dt)
            quick = ((self.filter.snr() >= FADE[0]) | (self.average.snr() < FADE[1]))[..., None]
            used = np.where(quick, fast, slow)
            variance = np.where(quick[..., 0], self.filter.variance, self.average.variance)
        else:
            used = l_hat
            variance = robust.measurement_variance(noise, l_hat, cfg.heading_noise)
        snr = robust.snr(used, variance)
        m_d, valid = seeking.guiding_direction(
            used, fallback, scale=seeking.reading_scale(positions, values, gradient=cfg.gradient,
                                                        wind=wind))
        searching = np.zeros(np.shape(valid), dtype=bool)
        if self.search is not None:
            centre = seeking.centroid(positions)
            spread = np.max(np.linalg.norm(positions - centre[..., None, :], axis=-1), axis=-1)
            heading = np.arctan2(fallback[..., 1], fallback[..., 0])
            searching, leg, _ = self.search.update(snr, valid, centre, spread, heading, dt,
                                                   np.mean(values, axis=-1))
            m_d = np.where(searching[..., None], leg, m_d)
            valid = valid & ~searching
        return GuidanceStep(used, m_d, valid, searching,
                            np.broadcast_to(np.sqrt(variance), snr.shape), snr)
