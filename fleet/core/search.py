"""Faint plumes: when no gradient stands out of the noise, fly an expanding square, not noise.

Far out in a plume the readings differ across the swarm by less than their noise, so L_hat
points anywhere and m_d wanders: the swarm drifts on a noise direction. `Search` decides, tick
by tick, whether there is a gradient to follow, and while there is none gives the direction of
a search pattern instead of m_d:

- **detect**: the filtered L_hat's signal-to-noise ratio (fleet.core.robust.LhatFilter.snr)
  against the thresholds of fleet.core.feedforward.FADE, with hysteresis: below FADE[0] (2)
  the gradient is untrusted, above FADE[1] (4) it is detected (the std being that of the
  error's length, a pure-noise L_hat passes 4 of it about once in 10^7 ticks). A tick whose
  m_d is not valid (L_hat ~ 0) is untrusted too.
- **enter**: after `after` seconds untrusted since the gradient was last detected (default
  2 l / u_r, the time to fly two length scales l of the field, fleet.core.fields.length_scale;
  the very first ticks count as long untrusted, so a swarm that starts in a faint plume
  searches at once), and only **out of the plume**. At the source the gradient truly
  vanishes and stays untrusted, but the readings are the highest the swarm has had: there it
  must orbit, not search. So the swarm's mean reading is smoothed over l / u_r seconds; its
  lowest value so far is the floor (the background), its highest on a tick with the gradient
  detected is the contact; a search may start only while the smoothed reading is below
  halfway from floor to contact (always, before any contact). Halfway, not a noise margin,
  so a background offset or the noise level changes nothing.
- **pattern**: an expanding square of the centroid from where the search starts. Legs of
  length a, a, 2a, 2a, 3a, 3a, ..., each turned a quarter left of the one before, the first
  along the direction the swarm was flying. The spacing a = max(2 D, 2 pi u_r / k, l), k the
  smaller of k_gamma and the turn-rate limit: the swarm's own width (so neighbouring legs'
  footprints touch), at least one full turn's circumference (so the turn at a corner does
  not eat the leg), and at least the field's
  length scale (a gradient becomes detectable within a few of them of its source, so
  shorter legs only add corners). A leg ends when the centroid has advanced its length
  along it.
- **leave**: as soon as the gradient is detected; the swarm seeks from there.

Vectorised over any leading shape (S swarms in the simulator, one in the station).
"""

from __future__ import annotations

import math

import numpy as np

from fleet.core.feedforward import FADE

MODES = ("none", "square")


def default_spacing(spread: np.ndarray | float, speed: float, k_gamma: float,
                    scale: float) -> np.ndarray:
    """a = max(2 D, 2 pi u_r / k_gamma, l) metres for a swarm of spread D metres in a field
    of length scale l metres."""
    return np.maximum(np.maximum(2.0 * np.asarray(spread, dtype=float),
                                 2 * math.pi * speed / k_gamma), scale)


def default_after(speed: float, scale: float) -> float:
    """Seconds untrusted before a search starts: 2 l / u_r, the time to fly two length
    scales of the field."""
    return 2.0 * scale / speed


class Search:
    """Detection and the expanding square of one swarm or of many (`shape`)."""

    def __init__(self, speed: float, k_gamma: float, scale: float, after: float = 0.0,
                 spacing: float = 0.0, shape: tuple[int, ...] = (),
                 max_rate: float = math.inf) -> None:
        self.speed, self.scale = float(speed), float(scale)
        self.k_gamma = min(float(k_gamma), float(max_rate))  # the turn's rate, for the spacing
        self.after = float(after) or default_after(speed, scale)
        self.spacing = float(spacing)  # 0: default_spacing at each search's start
        self.active = np.zeros(shape, dtype=bool)
        self.untrusted = np.full(shape, self.after)  # seconds untrusted without a break
        self.leg = np.zeros(shape, dtype=int)
        self.angle = np.zeros(shape)  # direction of the current leg, rad
        self.start = np.zeros(shape + (2,))  # centroid where the current leg began
        self.unit = np.zeros(shape)  # a, metres
        self.reading = np.full(shape, np.nan)  # the smoothed mean reading
        self.floor = np.full(shape, np.inf)  # its lowest so far
        self.contact = np.full(shape, -np.inf)  # its highest with the gradient detected

    def update(self, snr: np.ndarray, valid: np.ndarray | bool, centroid: np.ndarray,
               spread: np.ndarray | float, heading: np.ndarray, dt: float,
               reading: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One tick. snr (...) of the filtered L_hat, valid (...) m_d valid, centroid (..., 2)
        metres, spread (...) D metres, heading (...) rad: the direction the swarm flies now
        (the first leg's), reading (...) the swarm's mean reading. Returns (active (...) bool,
        direction (..., 2) unit vector of the leg while active, started (...) bool: a search
        began this tick)."""
        snr = np.where(np.asarray(valid, dtype=bool), snr, 0.0)
        detected, low = snr >= FADE[1], snr < FADE[0]
        self.untrusted = np.where(low, self.untrusted + dt, np.where(detected, 0.0,
                                                                       self.untrusted))
        out = self._out_of_plume(np.asarray(reading, dtype=float), detected, dt)
        # (a tolerance on the sum of float dt: the station and the simulator agree on the tick)
        started = ~self.active & low & out & (self.untrusted >= self.after - 1e-9)
        self.active = (self.active | started) & ~detected
        self._begin(started, centroid, spread, heading)
        self._advance(self.active & ~started, centroid)
        direction = np.stack([np.cos(self.angle), np.sin(self.angle)], axis=-1)
        return self.active.copy(), direction, started

    def _out_of_plume(self, reading: np.ndarray, detected: np.ndarray, dt: float) -> np.ndarray:
        """Smooth the mean reading, keep its floor and contact; whether a search may start."""
        gain = dt / (self.scale / self.speed + dt)
        self.reading = np.where(np.isnan(self.reading), reading,
                                self.reading + gain * (reading - self.reading))
        self.floor = np.minimum(self.floor, self.reading)
        self.contact = np.where(detected, np.maximum(self.contact, self.reading), self.contact)
        with np.errstate(invalid="ignore"):
            return ~np.isfinite(self.contact) | (
                self.reading - self.floor < 0.5 * (self.contact - self.floor))

    def _begin(self, started: np.ndarray, centroid: np.ndarray, spread, heading) -> None:
        unit = (np.broadcast_to(self.spacing, started.shape) if self.spacing > 0
                else default_spacing(spread, self.speed, self.k_gamma, self.scale))
        self.unit = np.where(started, unit, self.unit)
        self.leg = np.where(started, 0, self.leg)
        self.angle = np.where(started, heading, self.angle)
        self.start = np.where(started[..., None], centroid, self.start)

    def _advance(self, going: np.ndarray, centroid: np.ndarray) -> None:
        direction = np.stack([np.cos(self.angle), np.sin(self.angle)], axis=-1)
        along = np.einsum("...i,...i->...", centroid - self.start, direction)
        done = going & (along >= self.unit * (self.leg // 2 + 1))
        self.leg = np.where(done, self.leg + 1, self.leg)
        self.angle = np.where(done, self.angle + math.pi / 2, self.angle)
        self.start = np.where(done[..., None], centroid, self.start)
