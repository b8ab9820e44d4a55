"""A gas plume the wind shapes: the Gaussian plume of a point source of finite size.

A source at `source` (metres ENU) releases `rate` (units of the reading times m^3/s) at height
`height` m above home into a steady wind `wind` (m/s ENU, speed U). Downwind of it, at distance
x along the wind and y across it, the concentration at height z is the Gaussian plume with
ground reflection,

    C = rate / (2 pi U s_y s_z) exp(-y^2 / (2 s_y^2))
        [exp(-(z - H)^2 / (2 s_z^2)) + exp(-(z + H)^2 / (2 s_z^2))],

with the spreads s_y(x + x_v), s_z(x + x_v) of Briggs' open-country curves for the Pasquill
stability class (A very unstable .. D neutral .. F very stable; x in metres):

    class  s_y / x                     s_z / x
    A      0.22 (1 + 0.0001 x)^-1/2     0.20
    B      0.16 (1 + 0.0001 x)^-1/2     0.12
    C      0.11 (1 + 0.0001 x)^-1/2     0.08 (1 + 0.0002 x)^-1/2
    D      0.08 (1 + 0.0001 x)^-1/2     0.06 (1 + 0.0015 x)^-1/2
    E      0.06 (1 + 0.0001 x)^-1/2     0.03 (1 + 0.0003 x)^-1
    F      0.04 (1 + 0.0001 x)^-1/2     0.016 (1 + 0.0003 x)^-1

A point source has no size, and its plume none at the source: the source is given a radius r0,
and the plume comes from a virtual point x_v upwind of it, where s_y(x_v) = r0. Upwind of the
real source the concentration is its value at the source (x = 0) times exp(-x^2 / (2 r0^2)):
the source's own cloud, which the wind does not carry upwind.

Where its maximum lies: for a reading height z within about s_z(x_v) of H the concentration
falls downwind (the spreads grow) and upwind (the cloud), so the maximum is at the source
itself; far above or below H it lies downwind, where s_z has grown to about |z - H|.
`maximum(z)` finds it along the centreline; `source` is the maximum at the field's own reading
height `altitude`, the point a swarm seeking it at that height converges to. Readings at
another height (each aircraft's) are `value(points, altitudes)`. Without wind (U below
MIN_WIND) there is no plume: the source's cloud alone, round, of radius r0 and the plume's
peak at U = MIN_WIND. Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fleet.core.field_base import FieldError, as_pair

MIN_WIND = 0.5  # m/s: below it a plume is no longer carried (the formula's 1 / U)
BRIGGS = {  # class: (a_y, a_z, b_z, power_z), s_y = a_y x (1 + 1e-4 x)^-1/2,
    "A": (0.22, 0.20, 0.0, 0.0),  # s_z = a_z x (1 + b_z x)^-power_z
    "B": (0.16, 0.12, 0.0, 0.0),
    "C": (0.11, 0.08, 0.0002, 0.5),
    "D": (0.08, 0.06, 0.0015, 0.5),
    "E": (0.06, 0.03, 0.0003, 1.0),
    "F": (0.04, 0.016, 0.0003, 1.0),
}
STABILITIES = tuple(BRIGGS)


def spreads(x, stability: str) -> tuple[np.ndarray, np.ndarray]:
    """(s_y, s_z) metres at x > 0 metres downwind of a point source, Briggs open country."""
    a_y, a_z, b_z, p_z = BRIGGS[stability]
    x = np.asarray(x, dtype=float)
    return a_y * x / np.sqrt(1.0 + 1e-4 * x), a_z * x * (1.0 + b_z * x) ** -p_z


def _virtual_origin(radius: float, stability: str) -> float:
    """x_v m: the point-source distance at which s_y equals `radius` (bisection; s_y grows)."""
    lo, hi = 0.0, 1.0
    while spreads(hi, stability)[0] < radius:
        hi *= 2.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if spreads(mid, stability)[0] < radius else (lo, mid)
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class PlumeField:
    """The Gaussian plume of the module's docstring; points (..., 2) m ENU, readings at
    `altitude` m above home unless `value` is given each point's."""

    source_at: tuple[float, float]
    wind: tuple[float, float]
    rate: float = 1000.0
    height: float = 100.0
    radius: float = 20.0
    stability: str = "D"
    altitude: float = 100.0
    extent = None
    reads_altitude = True  # value() takes each point's height (fleet.core.sensor)
    _frame: tuple = field(init=False, repr=False, compare=False)
    _source: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.stability not in BRIGGS:
            raise FieldError(f"plume stability must be one of {', '.join(STABILITIES)}, got "
                             f"{self.stability!r}")
        for name in ("rate", "radius"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise FieldError(f"plume {name} must be a positive number, got {v}")
        for name in ("height", "altitude"):
            if not math.isfinite(getattr(self, name)):
                raise FieldError(f"plume {name} must be a finite number")
        object.__setattr__(self, "source_at", as_pair(self.source_at, "plume source"))
        east, north = as_pair(self.wind, "plume wind")
        speed = math.hypot(east, north)
        along = np.array([east, north]) / speed if speed > 0 else np.array([1.0, 0.0])
        x_v = _virtual_origin(self.radius, self.stability)
        object.__setattr__(self, "_frame", (along, max(speed, MIN_WIND), x_v))
        object.__setattr__(self, "_source", self.maximum())

    def value(self, points, altitudes=None) -> np.ndarray:
        """The concentration at `points` (..., 2) m, each at `altitudes` (...) m above home
        (default: the field's `altitude`)."""
        along, speed, x_v = self._frame
        d = np.asarray(points, dtype=float) - np.asarray(self.source_at)
        x = d @ along
        y = d[..., 1] * along[0] - d[..., 0] * along[1]
        z = np.broadcast_to(self.altitude if altitudes is None else
                            np.asarray(altitudes, dtype=float), x.shape)
        s_y, s_z = spreads(np.maximum(x, 0.0) + x_v, self.stability)
        h = self.height
        vertical = (np.exp(-0.5 * ((z - h) / s_z) ** 2) + np.exp(-0.5 * ((z + h) / s_z) ** 2))
        c = self.rate / (2.0 * math.pi * speed * s_y * s_z) * np.exp(-0.5 * (y / s_y) ** 2)
        upwind = np.exp(-0.5 * (np.minimum(x, 0.0) / self.radius) ** 2)
        return c * vertical * upwind

    def gradient(self, points, altitudes=None, step: float = 0.01) -> np.ndarray:
        """grad C (..., 2) per metre at `points`, by central differences `step` m apart (the
        plume's upwind edge at the source is a ridge: one-sided there)."""
        p = np.asarray(points, dtype=float)
        out = np.empty(p.shape)
        for k in range(2):
            e = np.zeros(2)
            e[k] = step
            out[..., k] = (self.value(p + e, altitudes) - self.value(p - e, altitudes)) / (2 * step)
        return out

    def maximum(self, altitude: float | None = None) -> np.ndarray:
        """(2,) m ENU: where the concentration at `altitude` m (default the field's) is
        largest: on the centreline, at the source or downwind of it (golden-section search
        over the plume's first kilometres, then refined)."""
        along, _, x_v = self._frame
        z = self.altitude if altitude is None else float(altitude)
        source = np.asarray(self.source_at)
        xs = np.concatenate([[0.0], np.geomspace(0.1, 20000.0, 400)])
        values = self.value(source + xs[:, None] * along, np.full(len(xs), z))
        k = int(np.argmax(values))
        lo, hi = xs[max(k - 1, 0)], xs[min(k + 1, len(xs) - 1)]
        for _ in range(60):  # golden section on [lo, hi]
            a, b = hi - 0.618 * (hi - lo), lo + 0.618 * (hi - lo)
            va, vb = (float(self.value(source + t * along, z)) for t in (a, b))
            lo, hi = (a, hi) if va < vb else (lo, b)
        return source + 0.5 * (lo + hi) * along

    @property
    def source(self) -> np.ndarray:
        return self._source.copy()

    @property
    def peak(self) -> float:
        """The largest concentration at the field's `altitude`."""
        return float(self.value(self.maximum()))

    @property
    def hessian_bound(self) -> float:
        """An estimate of sup ||H||: the peak over the square of the plume's narrowest spread
        there (the source's radius), as for a Gaussian of that width; the ridge at the source
        has a jump in the along-wind slope, which no bound covers."""
        return float(2.0 * self.peak / self.radius**2)

    def describe(self) -> dict:
        """JSON-ready, as fleet.core.fields.describe gives it."""
        return {"model": "plume", "source": list(self.source_at), "wind": list(self.wind),
                "rate": self.rate, "height": self.height, "radius": self.radius,
                "stability": self.stability, "altitude": self.altitude}

    @classmethod
    def from_description(cls, d: dict) -> PlumeField:
        return cls(source_at=as_pair(d["source"], "plume source"),
                   wind=as_pair(d["wind"], "plume wind"), rate=float(d["rate"]),
                   height=float(d["height"]), radius=float(d["radius"]),
                   stability=str(d["stability"]), altitude=float(d["altitude"]))
