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


LATE_TOLERANCE = 0.05  # wall s: reports later than this mean the clock ran ahead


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
        refit_interval: float = 0.25,
        wall=time.monotonic,
    ) -> None:
        self.rate = float(initial_rate)
        self._wall = wall
        self._window = window
        self._min_span = min_span
        self._spacing = min_span / window * 2.0
        self._refit_interval = refit_interval
        self._samples: dict[int, deque[tuple[float, float]]] = {}
        self._offsets: dict[int, float] = {}
        self._last_vehicle: dict[int, float] = {}
        self._anchor_wall = wall()
        self._anchor_time = 0.0
        self._returned = 0.0
        self._freshest = (-np.inf, self._anchor_wall)  # newest report: (mission time, wall)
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
        last = self._last_vehicle.get(source)
        if last is None or vehicle_time < last - 1.0:  # new source, or a reboot
            self._offsets[source] = self._extrapolate(wall_time) - vehicle_time
            self._samples[source] = deque(maxlen=self._window)
        self._last_vehicle[source] = vehicle_time
        mission = vehicle_time + self._offsets[source]
        ahead = mission - self._extrapolate(wall_time)
        if mission > self._freshest[0]:
            self._freshest = (mission, wall_time)
            # Behind by more than network jitter: the clock ran ahead (a stalled simulator or
            # an overestimated rate). Re-anchor lower; now() holds until the vehicles catch up.
            if ahead < -LATE_TOLERANCE * self.rate:
                self._anchor_time, self._anchor_wall = mission, wall_time
        if ahead > 0:
            self._anchor_time, self._anchor_wall = mission, wall_time
        samples = self._samples[source]
        # At a high speed-up telemetry arrives hundreds of times a wall second; thinning it
        # lets the window span enough wall time for a fit.
        if not samples or wall_time - samples[-1][0] >= self._spacing:
            samples.append((wall_time, vehicle_time))
        if wall_time >= self._next_fit:
            self._next_fit = wall_time + self._refit_interval
            self._refit(wall_time)

    def _refit(self, wall: float) -> None:
        slopes = []
        sources = list(self._samples.values())
        # A few dozen sources pin the rate down; more only cost time with N = 200 vehicles.
        for samples in sources[:: max(1, len(sources) // 24)]:
            if len(samples) < 3 or samples[-1][0] - samples[0][0] < self._min_span:
                continue
            s = np.asarray(samples)
            dw = s[:, None, 0] - s[None, :, 0]
            dv = s[:, None, 1] - s[None, :, 1]
            usable = dw > 0.05 * (s[-1, 0] - s[0, 0])
            if usable.any():
                slopes.append(float(np.median(dv[usable] / dw[usable])))
        if slopes:
            rate = float(np.clip(np.median(slopes), 1e-3, 1e4))
            self._anchor_time, self._anchor_wall = self._extrapolate(wall), wall
            self.rate = rate
