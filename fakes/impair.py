"""A radio link's faults between one fake aircraft and its ground station, per direction.

`Impairment` says what happens to each datagram: lost with probability `loss`, delayed by
`latency` plus up to `jitter` (uniform), sent twice with probability `duplicate`, held back by
REORDER_DELAY more with probability `reorder` so that later ones overtake it. Times are seconds
of simulation time, so a mission flies the same link at any --speedup. `Links` keeps the
datagrams in flight, in both directions of every aircraft, on one heap ordered by due time.

A radio also has a byte rate: with `rate` (bytes per second) each datagram waits for the ones
before it to be sent, one after another, and one that finds more than `queue` bytes waiting is
dropped, as a telemetry radio's buffer overflows. A shared channel (`Radio`, --radio) is the one
radio of a multipoint network: every datagram of every aircraft, both ways, takes its turn on it.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

REORDER_DELAY = 0.05  # s of simulation time a reordered datagram is held back by


@dataclass(frozen=True)
class Impairment:
    """loss, duplicate, reorder: probabilities in [0, 1); latency, jitter: seconds >= 0; rate:
    bytes per second of simulation time the link carries (0: no limit); queue: bytes it holds
    waiting before it drops (0: one second of `rate`)."""

    loss: float = 0.0
    latency: float = 0.0
    jitter: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    rate: float = 0.0
    queue: float = 0.0

    @property
    def clean(self) -> bool:
        """True when nothing is lost, delayed, duplicated, reordered or rate-limited."""
        return not (self.loss or self.latency or self.jitter or self.duplicate or self.reorder
                    or self.rate)


class Channel:
    """A radio's byte rate and buffer: when each datagram is through, or None when it is
    dropped for a full buffer. Times are seconds of simulation time."""

    def __init__(self, rate: float, queue: float = 0.0) -> None:
        self.rate = rate
        self.queue = queue or rate  # one second's worth by default
        self.busy_until = 0.0
        self.dropped = 0

    def through(self, now: float, size: int) -> float | None:
        """The time a `size`-byte datagram offered at `now` has been sent, or None (dropped)."""
        start = max(now, self.busy_until)
        if (start - now) * self.rate + size > self.queue:
            self.dropped += 1
            return None
        self.busy_until = start + size / self.rate
        return self.busy_until


@dataclass(frozen=True)
class LinkSpec:
    """An impairment of aircraft `sysid` (0: every aircraft) on `direction`: "down" (to the
    ground station), "up" (from it) or "both"."""

    sysid: int
    direction: str
    impairment: Impairment


class Links:
    """Every aircraft's impaired directions, and the datagrams they hold.

    Args:
        specs: the LinkSpecs (later ones override earlier ones for the same aircraft and way).
        n: how many aircraft.
        rng: the random generator of the losses and delays (seeded for repeatable runs).
    """

    def __init__(self, specs, n: int, rng: np.random.Generator,
                 shared: Channel | None = None) -> None:
        self.rng = rng
        self.ways: dict[tuple[int, str], Impairment] = {}
        for spec in specs:
            ids = range(n) if spec.sysid == 0 else [spec.sysid - 1]
            ways = ("down", "up") if spec.direction == "both" else (spec.direction,)
            for i in ids:
                for way in ways:
                    self.ways[(i, way)] = spec.impairment
        self.ways = {k: v for k, v in self.ways.items() if not v.clean}
        self.channels = {k: Channel(v.rate, v.queue) for k, v in self.ways.items() if v.rate}
        self.shared = shared
        self._heap: list[tuple[float, int, str, int, bytes, object]] = []
        self._count = 0
        self.lost = self.delayed = self.duplicated = 0

    @property
    def overflowed(self) -> int:
        """Datagrams dropped for a full radio buffer, on every channel."""
        return sum(c.dropped for c in self.channels.values()) + (
            self.shared.dropped if self.shared is not None else 0)

    def impaired(self, i: int, way: str) -> bool:
        """Whether aircraft i's `way` ("down" or "up") is impaired at all."""
        return (i, way) in self.ways or self.shared is not None

    def pass_through(self, now: float, i: int, way: str, data: bytes, addr) -> list[bytes]:
        """Take one datagram of aircraft i on `way` at simulation time `now`: returns the copies
        to deliver at once; the delayed ones come out of `due` later, the lost ones never."""
        imp = self.ways.get((i, way))
        if imp is None and self.shared is None:
            return [data]
        sent = self._on_air(now, (i, way), len(data))
        if sent is None:
            return []
        if imp is None:
            return self._hold(now, sent - now, way, i, data, addr)
        rng = self.rng
        copies = 2 if imp.duplicate and rng.random() < imp.duplicate else 1
        self.duplicated += copies - 1
        now_out = []
        for _ in range(copies):
            if imp.loss and rng.random() < imp.loss:
                self.lost += 1
                continue
            delay = sent - now + imp.latency + (rng.uniform(0.0, imp.jitter) if imp.jitter
                                                else 0.0)
            if imp.reorder and rng.random() < imp.reorder:
                delay += REORDER_DELAY
            now_out.extend(self._hold(now, delay, way, i, data, addr))
        return now_out

    def _on_air(self, now: float, key: tuple[int, str], size: int) -> float | None:
        """When a datagram of `size` bytes is through its link's radio and the shared one (now
        without either), None when a full buffer drops it."""
        sent = now
        channel = self.channels.get(key)
        if channel is not None and (sent := channel.through(now, size)) is None:
            return None
        if self.shared is not None:
            return self.shared.through(sent, size)
        return sent

    def _hold(self, now: float, delay: float, way: str, i: int, data: bytes, addr
              ) -> list[bytes]:
        """`data` at once (no delay), else held on the heap until now + delay."""
        if delay <= 0.0:
            return [data]
        self.delayed += 1
        self._count += 1
        heapq.heappush(self._heap, (now + delay, self._count, way, i, data, addr))
        return []

    def due(self, now: float) -> list[tuple[str, int, bytes, object]]:
        """The held datagrams due by simulation time `now`: (way, aircraft, data, address)."""
        out = []
        heap = self._heap
        while heap and heap[0][0] <= now:
            _, _, way, i, data, addr = heapq.heappop(heap)
            out.append((way, i, data, addr))
        return out
