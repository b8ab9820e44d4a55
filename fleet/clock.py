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


class VehicleClock:
    """Mission time on the vehicles' time scale, with the rate fitted over recent samples.

    Per source, the last `window` samples are kept; every `refit_interval` wall seconds the
    rate is refitted as the Theil-Sen slope (median of pairwise slopes, robust to network
    jitter and the odd late packet) of vehicle time against wall receipt time, and the median
    over sources is taken. A source whose time jumps backwards (a reboot) starts afresh. When
    the rate changes, mission time is re-anchored so `now()` stays continuous and monotonic.

    Args:
        initial_rate: vehicle seconds per wall second assumed until samples span `min_span`.
        window: samples kept per source.
        min_span: wall seconds a source's samples must span before it counts.
        refit_interval: wall seconds between refits.
    """

    def __init__(
        self,
        initial_rate: float = 1.0,
        window: int = 40,
        min_span: float = 0.2,
        refit_interval: float = 0.25,
    ) -> None:
        self.rate = float(initial_rate)
        self._window = window
        self._min_span = min_span
        self._spacing = min_span / window * 2.0
        self._refit_interval = refit_interval
        self._samples: dict[int, deque[tuple[float, float]]] = {}
        self._anchor_wall = time.monotonic()
        self._anchor_time = 0.0
        self._next_fit = self._anchor_wall + refit_interval

    def now(self) -> float:
        """Seconds of vehicle time since the clock started (continuous, non-decreasing)."""
        return self._anchor_time + self.rate * (time.monotonic() - self._anchor_wall)

    def wall_seconds(self, vehicle_seconds: float) -> float:
        """Wall seconds that `vehicle_seconds` of vehicle time take at the current rate."""
        return vehicle_seconds / self.rate

    def observe(self, source: int, vehicle_time: float, wall_time: float) -> None:
        """Record a sample: `source` reported `vehicle_time` (s) at monotonic `wall_time` (s)."""
        samples = self._samples.get(source)
        if samples is None:
            samples = self._samples[source] = deque(maxlen=self._window)
        elif samples and vehicle_time < samples[-1][1] - 1.0:
            samples.clear()
        elif samples and wall_time - samples[-1][0] < self._spacing:
            # At a high speed-up telemetry arrives hundreds of times a wall second; thinning it
            # makes the window span enough wall time for a fit.
            return
        samples.append((wall_time, vehicle_time))
        if wall_time >= self._next_fit:
            self._next_fit = wall_time + self._refit_interval
            self._refit()

    def _refit(self) -> None:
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
        if not slopes:
            return
        rate = float(np.clip(np.median(slopes), 1e-3, 1e4))
        now_wall = time.monotonic()
        self._anchor_time += self.rate * (now_wall - self._anchor_wall)
        self._anchor_wall = now_wall
        self.rate = rate
