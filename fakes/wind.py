"""The wind each fake aircraft flies in, as ArduPilot's SITL sets it: SIM_WIND_SPD, SIM_WIND_DIR
and SIM_WIND_TURB, per vehicle (each SITL instance has its own), plus a wind that turns.

Steady part: SIM_WIND_SPD m/s from SIM_WIND_DIR degrees (where the wind comes from, clockwise from
North, as SITL and ArduPlane's WIND message have it), turned by `turn_rate` degrees per second of
simulation time since the start (positive: the direction it comes from veers clockwise).

Gusts: SIM_WIND_TURB is the standard deviation (m/s) of each horizontal component of a random wind
added to the steady one, as SITL's turbulence (whose IIR-filtered noise is scaled so that its
standard deviation is SIM_WIND_TURB). SITL's noise is nearly white (its filter's time constant is
a few hundredths of a second); here each component is a first-order Gauss-Markov process with time
constant `tau` s, the first-order form of the Dryden longitudinal gust model (tau = L / V, about
200 m of turbulence length at 50-100 m up over 15 m/s: 10-15 s). Its power spectral density is

    S(f) = 4 sigma^2 tau / (1 + (2 pi f tau)^2)   (one-sided, m^2/s^2 per Hz),

its autocorrelation sigma^2 exp(-|lag| / tau). Each step draws the exact discrete update
g <- g a + sigma sqrt(1 - a^2) n, a = exp(-dt / tau), n standard normal, so the statistics hold at
any step size. Each vehicle's gusts are its own (independent SITL instances); no gusts on the
ground.
"""

from __future__ import annotations

import math

import numpy as np

from fakes import params as P

GUST_TAU_S = 10.0


def from_vector(east: float, north: float) -> tuple[float, float]:
    """(speed m/s, SIM_WIND_DIR degrees: where it comes from, clockwise from North in [0, 360))
    of a wind blowing with velocity (east, north) m/s."""
    speed = math.hypot(east, north)
    return speed, (math.degrees(math.atan2(-east, -north)) % 360.0 if speed > 0 else 180.0)


def wind_message(east, north) -> tuple[np.ndarray, np.ndarray]:
    """(direction deg, speed m/s) of ArduPlane's WIND message for wind velocities east, north
    (N,) m/s: direction = degrees(atan2(-wind.y, -wind.x)) of the NED vector, in (-180, 180]."""
    east, north = np.asarray(east, dtype=float), np.asarray(north, dtype=float)
    return np.degrees(np.arctan2(-east, -north)), np.hypot(east, north)


class Wind:
    """The wind of n aircraft: steady (from their parameter rows), turning, and gusty.

    Attributes:
        east, north: (N,) m/s, each vehicle's wind velocity now (steady plus gust).
        gust: (N, 2) m/s, the gust part (east, north).
        turned: degrees the steady wind has turned since the start.
    """

    def __init__(self, n: int, *, turn_rate: float = 0.0, tau: float = GUST_TAU_S,
                 seed: int = 0) -> None:
        if not tau > 0:
            raise ValueError(f"gust time constant must be positive, not {tau!r}")
        self.turn_rate = float(turn_rate)
        self.tau = float(tau)
        self.rng = np.random.default_rng(seed)
        self.gust = np.zeros((n, 2))
        self.turned = 0.0
        self.east = np.zeros(n)
        self.north = np.zeros(n)

    def steady(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N,) east and north m/s of the steady wind the parameter rows `params` set, turned."""
        speed = params[:, P.INDEX["SIM_WIND_SPD"]]
        towards = np.radians(params[:, P.INDEX["SIM_WIND_DIR"]] + self.turned) + math.pi
        return speed * np.sin(towards), speed * np.cos(towards)

    def update(self, params: np.ndarray, airborne: np.ndarray, dt: float) -> None:
        """Advance by dt s of simulation time: turn the steady wind, draw the gusts."""
        self.turned = (self.turned + self.turn_rate * dt) % 360.0
        sigma = np.maximum(params[:, P.INDEX["SIM_WIND_TURB"]], 0.0)
        if dt > 0 and np.any(sigma > 0):
            a = math.exp(-dt / self.tau)
            noise = self.rng.standard_normal(self.gust.shape)
            self.gust = self.gust * a + (sigma * math.sqrt(1.0 - a * a))[:, None] * noise
        else:
            self.gust = np.where(sigma[:, None] > 0, self.gust, 0.0)
        self.gust[~airborne] = 0.0
        east, north = self.steady(params)
        self.east, self.north = east + self.gust[:, 0], north + self.gust[:, 1]
