"""Clocks: the station runs on vehicle (simulation) time, measured against the wall clock.

A vehicle's time_boot_ms runs K times faster than the wall clock when SITL or our fakes run at
``--speedup K``. `VehicleClock` estimates K from the (vehicle time, wall receipt time) samples
of every vehicle and integrates it into one continuous mission time, so heartbeats, time-outs
and the control rate follow simulation time even when a vehicle goes silent (its own time stops
arriving but the others' keeps the estimate alive). `WallClock` is the same interface at rate 1.

Both give ``now()`` in seconds since the clock was created, on the vehicle time scale, and
``rate``, vehicle seconds per wall second; ``wall_seconds(dt)`` turns a vehicle-time interval
into the wall time to wait for it.
"""

from __future__ import annotations

import time
from collections import deque
from typing import Protocol

import numpy as np


class Clock(Protocol):
    """What the link and the station need of a clock."""

    rate: float

    def now(self) -> float:
        """Seconds of vehicle time since the clock started."""
        ...

    def wall_seconds(self, vehicle_seconds: float) -> float:
        """Wall seconds that `vehicle_seconds` of vehicle time currently take."""
        ...

    def observe(self, source: int, vehicle_time: float, wall_time: float) -> None:
        """Record that `source` reported `vehicle_time` (s) at monotonic `wall_time` (s)."""
        ...

    def observe_many(self, reports: list[tuple[int, float]], wall_time: float) -> None:
        """`observe` each (source, vehicle time s) of `reports`, in order, all received at
        monotonic `wall_time` (s)."""
        ...


class WallClock:
    """Vehicle time is wall time (rate 1): real aircraft, or tests that want the plain clock."""

    rate = 1.0

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        """Seconds of wall time since the clock started."""
        return time.monotonic() - self._t0

    def wall_seconds(self, vehicle_seconds: float) -> float:
        """The same interval: wall and vehicle time run together."""
        return vehicle_seconds

    def observe(self, source: int, vehicle_time: float, wall_time: float) -> None:
        """Ignored: a wall clock needs no samples."""

    def observe_many(self, reports: list[tuple[int, float]], wall_time: float) -> None:
        """Ignored: a wall clock needs no samples."""


LATE_TOLERANCE = 0.05  # wall s: reports later than this mean the clock ran ahead
FIT_SOURCES = 12  # sources the rate is fitted over, evenly chosen among those heard


class VehicleClock:
    """Mission time that follows the vehicles' own reported time (time_boot_ms).

    Each vehicle's time is mapped onto mission time by an offset fixed when it is first heard
    (so vehicles booted at different moments agree), and mission time is anchored to the
    freshest report: a report ahead of the extrapolated clock moves it forward at once, and a
    clock that has run ahead of every recent report waits for the vehicles (it never goes
    back). Between reports it runs at `rate`, the Theil-Sen slope (median of pairwise slopes,
    robust to network jitter and the odd late packet) of vehicle time against wall receipt
    time, refitted every `refit_interval` and taken as the median over sources. So a simulator
    that stalls stalls the mission clock too, instead of making every vehicle look lost.

    Args:
        initial_rate: vehicle seconds per wall second assumed before the first fit (pass the
            simulation's speed-up when it is known).
        window: samples kept per source for the rate fit.
        min_span: wall seconds a source's samples must span before it counts in the fit.
        refit_interval: wall seconds between refits.
        wall: the monotonic wall clock, seconds (injectable for tests).
    """

    def __init__(
        self,
        initial_rate: float = 1.0,
        window: int = 40,
        min_span: float = 0.2,
        refit_interval: float = 0.5,
        wall=time.monotonic,
    ) -> None:
        self.rate = float(initial_rate)
        self._wall = wall
        self._window = window
        self._min_span = min_span
        self._spacing = min_span / window * 2.0
        self._refit_interval = refit_interval
        self._sources: dict[int, _Source] = {}
        self._anchor_wall = wall()
        self._anchor_time = 0.0
        self._returned = 0.0
        self._freshest = -np.inf  # mission time of the newest report
        self._next_fit = self._anchor_wall + refit_interval

    def _extrapolate(self, wall: float) -> float:
        return self._anchor_time + self.rate * (wall - self._anchor_wall)

    def now(self) -> float:
        """Seconds of vehicle time since the clock started (continuous, non-decreasing)."""
        self._returned = max(self._returned, self._extrapolate(self._wall()))
        return self._returned

    def wall_seconds(self, vehicle_seconds: float) -> float:
        """Wall seconds that `vehicle_seconds` of vehicle time take at the current rate."""
        return vehicle_seconds / self.rate

    def observe(self, source: int, vehicle_time: float, wall_time: float) -> None:
        """Record that `source` reported `vehicle_time` (s) at monotonic `wall_time` (s)."""
        self.observe_many(((source, vehicle_time),), wall_time)

    def observe_many(self, reports, wall_time: float) -> None:
        """`observe` each (source, vehicle time s) of `reports`, in order, all received at
        monotonic `wall_time` (s)."""
        # Runs for every position report (N = 200 vehicles at 40 Hz), a link's read round in
        # one call: the anchor in locals, one lookup per report.
        sources, rate, spacing = self._sources, self.rate, self._spacing
        anchor_time, anchor_wall, freshest = self._anchor_time, self._anchor_wall, self._freshest
        late = -LATE_TOLERANCE * rate
        for source, vehicle_time in reports:
            src = sources.get(source)
            if src is None or vehicle_time < src.last - 1.0:  # new source, or a reboot
                src = sources[source] = _Source(
                    anchor_time + rate * (wall_time - anchor_wall) - vehicle_time, self._window)
            src.last = vehicle_time
            mission = vehicle_time + src.offset
            ahead = mission - (anchor_time + rate * (wall_time - anchor_wall))
            if mission > freshest:
                freshest = mission
                # Behind by more than network jitter: the clock ran ahead (a stalled simulator
                # or an overestimated rate). Re-anchor lower; now() holds until the vehicles
                # catch up.
                if ahead < late:
                    anchor_time, anchor_wall = mission, wall_time
            if ahead > 0:
                anchor_time, anchor_wall = mission, wall_time
            # At a high speed-up telemetry arrives hundreds of times a wall second; thinning
            # it lets the window span enough wall time for a fit.
            if wall_time - src.sampled >= spacing:
                src.samples.append((wall_time, vehicle_time))
                src.sampled = wall_time
        self._anchor_time, self._anchor_wall, self._freshest = anchor_time, anchor_wall, freshest
        if wall_time >= self._next_fit:
            self._next_fit = wall_time + self._refit_interval
            self._refit(wall_time)

    def _refit(self, wall: float) -> None:
        sources = list(self._sources.values())
        # A dozen sources pin the rate down (its median over them); more only cost time, and
        # with N = 200 vehicles the fit was a twentieth of the station's CPU.
        chosen = [src.samples for src in sources[:: max(1, len(sources) // FIT_SOURCES)]
                  if len(src.samples) >= 3
                  and src.samples[-1][0] - src.samples[0][0] >= self._min_span]
        if not chosen:
            return
        slopes = []
        full = [s for s in chosen if len(s) == self._window]
        if full:  # the usual case, all at once: (S, W, 2) samples
            s = np.asarray(full)
            slopes.extend(_theil_sen(s[:, :, 0], s[:, :, 1]))
        for samples in chosen:
            if len(samples) != self._window:
                s = np.asarray(samples)
                slopes.extend(_theil_sen(s[None, :, 0], s[None, :, 1]))
        slopes = [m for m in slopes if np.isfinite(m)]
        if slopes:
            rate = float(np.clip(np.median(slopes), 1e-3, 1e4))
            self._anchor_time, self._anchor_wall = self._extrapolate(wall), wall
            self.rate = rate


class _Source:
    """What the clock keeps of one vehicle: its offset onto mission time, its last report
    and the thinned (wall, vehicle time) samples of the rate fit."""

    __slots__ = ("offset", "last", "samples", "sampled")

    def __init__(self, offset: float, window: int) -> None:
        self.offset = offset
        self.last = -np.inf
        self.samples: deque[tuple[float, float]] = deque(maxlen=window)
        self.sampled = -np.inf  # wall time of the newest sample


def _theil_sen(wall: np.ndarray, vehicle: np.ndarray) -> list[float]:
    """Per row of (S, W) sample arrays (in arrival order), the median slope d vehicle / d wall
    over the sample pairs at least 5 % of the row's wall span apart (NaN when there is none)."""
    rows, width = wall.shape
    earlier, later = np.triu_indices(width, 1)
    dw = wall[:, later] - wall[:, earlier]
    dv = vehicle[:, later] - vehicle[:, earlier]
    # Each pair once; the slope is the same either way round (arrival order need not be
    # wall order).
    usable = np.abs(dw) > 0.05 * (wall[:, -1] - wall[:, 0])[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(usable, dv / dw, np.nan)
    ratio.sort(axis=1)  # NaNs last: the usable slopes of each row come first, in order
    k = usable.sum(axis=1)
    r = np.arange(rows)
    lo, hi = np.maximum(k - 1, 0) // 2, k // 2
    with np.errstate(invalid="ignore"):
        out = np.where(k > 0, 0.5 * (ratio[r, lo] + ratio[r, hi]), np.nan)
    return out.tolist()
