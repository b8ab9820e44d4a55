"""A radio link's faults between one fake aircraft and its ground station, per direction.

`Impairment` says what happens to each datagram: lost with probability `loss`, delayed by
`latency` plus up to `jitter` (uniform), sent twice with probability `duplicate`, held back by
REORDER_DELAY more with probability `reorder` so that later ones overtake it. Times are seconds
of simulation time, so a mission flies the same link at any --speedup. `Links` keeps the
datagrams in flight, in both directions of every aircraft, on one heap ordered by due time.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

REORDER_DELAY = 0.05  # s of simulation time a reordered datagram is held back by


@dataclass(frozen=True)
class Impairment:
    """loss, duplicate, reorder: probabilities in [0, 1); latency, jitter: seconds >= 0."""

    loss: float = 0.0
    latency: float = 0.0
    jitter: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0

    @property
    def clean(self) -> bool:
        """True when nothing is lost, delayed, duplicated or reordered."""
        return not (self.loss or self.latency or self.jitter or self.duplicate or self.reorder)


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

    def __init__(self, specs, n: int, rng: np.random.Generator) -> None:
        self.rng = rng
        self.ways: dict[tuple[int, str], Impairment] = {}
        for spec in specs:
            ids = range(n) if spec.sysid == 0 else [spec.sysid - 1]
            ways = ("down", "up") if spec.direction == "both" else (spec.direction,)
            for i in ids:
                for way in ways:
                    self.ways[(i, way)] = spec.impairment
        self.ways = {k: v for k, v in self.ways.items() if not v.clean}
        self._heap: list[tuple[float, int, str, int, bytes, object]] = []
        self._count = 0
        self.lost = self.delayed = self.duplicated = 0

    def impaired(self, i: int, way: str) -> bool:
        """Whether aircraft i's `way` ("down" or "up") is impaired at all."""
        return (i, way) in self.ways

    def pass_through(self, now: float, i: int, way: str, data: bytes, addr) -> list[bytes]:
        """Take one datagram of aircraft i on `way` at simulation time `now`: returns the copies
        to deliver at once; the delayed ones come out of `due` later, the lost ones never."""
        imp = self.ways.get((i, way))
        if imp is None:
            return [data]
        rng = self.rng
        copies = 2 if imp.duplicate and rng.random() < imp.duplicate else 1
        self.duplicated += copies - 1
        now_out = []
        for _ in range(copies):
            if imp.loss and rng.random() < imp.loss:
                self.lost += 1
                continue
            delay = imp.latency + (rng.uniform(0.0, imp.jitter) if imp.jitter else 0.0)
            if imp.reorder and rng.random() < imp.reorder:
                delay += REORDER_DELAY
            if delay <= 0.0:
                now_out.append(data)
                continue
            self.delayed += 1
            self._count += 1
            heapq.heappush(self._heap, (now + delay, self._count, way, i, data, addr))
        return now_out

    def due(self, now: float) -> list[tuple[str, int, bytes, object]]:
        """The held datagrams due by simulation time `now`: (way, aircraft, data, address)."""
        out = []
        heap = self._heap
        while heap and heap[0][0] <= now:
            _, _, way, i, data, addr = heapq.heappop(heap)
            out.append((way, i, data, addr))
        return out
