"""What the wind means for the mission: the straight-line bound at the ground speed it allows,
and the warnings a pilot needs (the wind is faster than the aircraft, or leaves too little time).

The swarm's wind estimate (fleet.core.wind, kept by the tick) is judged once it has settled,
one time constant after its first sample: along the line from where the swarm began to the
source, an aircraft at the mission's airspeed makes good `ground_speed`; the bound is the
distance less epsilon over that. The summary's bound uses the estimate's mean over the flight.
"""

from __future__ import annotations

import math

import numpy as np

from fleet.core import wind as air
from fleet.records import EventKind


class WindWatch:
    """The wind's consequences for `station` (a fleet.station.station.Station)."""

    def __init__(self, station) -> None:
        self.station = station
        self.start: np.ndarray | None = None  # (2,) the centroid at the first tick, m
        self.distance = math.nan  # its distance to the source then, m
        self.judged = False
        self.overpowered = False  # the wind is faster than the airspeed (said once a spell)

    def tick(self, t: float, centroid: np.ndarray, distance: float) -> None:
        """After the control tick at mission time `t` with the members' `centroid` (2,) m and
        its `distance` to the source (m, NaN without one)."""
        if self.start is None and np.all(np.isfinite(centroid)) and math.isfinite(distance):
            self.start, self.distance = np.asarray(centroid, dtype=float).copy(), distance
        est = self.station.swarm.wind
        if not est.known or t - est.since < est.tau:
            return
        speed = self.station.config.speed
        strength = float(np.hypot(*est.vector))
        if strength >= speed and not self.overpowered:
            self.station.note(EventKind.SWARM, "warn", f"wind {air.describe(est.vector)} is "
                              f"faster than the airspeed ({speed:g} m/s): the swarm drifts "
                              "downwind and holds as close as it can")
            self.overpowered = True
        elif strength < 0.9 * speed:  # said again only after it eased
            self.overpowered = False
        if not self.judged and self.start is not None:
            self.judged = True
            self._judge(t, est.vector)

    def _judge(self, t: float, wind: np.ndarray) -> None:
        """Say once what the settled wind allows toward the source, and whether the mission's
        duration is long enough for it."""
        cfg, source = self.station.config, self.station.controller.config.source
        if source is None:
            return
        g, bound = self.bound(wind)
        what = f"wind {air.describe(wind)} (the swarm's estimate)"
        if g <= 0.0:
            self.station.note(EventKind.SWARM, "warn", f"{what}: at {cfg.speed:g} m/s airspeed "
                              "no aircraft makes progress toward the source")
        elif bound > cfg.duration:
            self.station.note(EventKind.SWARM, "warn", f"{what}: {g:.1f} m/s over ground toward "
                              f"the source, at least {bound:.0f} s to reach it; the mission's "
                              f"duration is {cfg.duration:g} s")
        else:
            self.station.note(EventKind.SWARM, "info", f"{what}: {g:.1f} m/s over ground toward "
                              f"the source, straight-line bound {bound:.1f} s")

    def bound(self, wind: np.ndarray) -> tuple[float, float]:
        """(ground speed m/s, straight-line bound s) along the line from the start to the
        source in `wind` (2,) m/s; (NaN, NaN) before a start or without a source; the bound is
        inf where the ground speed is 0."""
        cfg, source = self.station.config, self.station.controller.config.source
        if self.start is None or source is None or not np.all(np.isfinite(wind)):
            return math.nan, math.nan
        line = np.asarray(source, dtype=float) - self.start
        length = float(np.hypot(*line))
        u = line / length if length > 0 else np.array([1.0, 0.0])
        g = air.ground_speed(u, wind, cfg.speed)
        gap = max(self.distance - cfg.epsilon, 0.0)
        return g, (gap / g if g > 0 else math.inf)

    def summary(self) -> dict:
        """The wind the summary names: the estimate's mean over the flight, its last spread and
        the ground speed and bound it gives ({} before any estimate)."""
        est = self.station.swarm.wind
        if not est.known:
            return {}
        mean = est.mean()
        g, bound = self.bound(mean)
        return {"east": float(mean[0]), "north": float(mean[1]),
                "speed": float(np.hypot(*mean)), "from_deg": air.compass_from(mean),
                "spread": est.spread, "ground_speed": g, "bound": bound}
