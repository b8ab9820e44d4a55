"""Bytes on the radio per aircraft, each way: what the link budget (fleet.link.budget) is held to.

The link counts every datagram's bytes it reads from a system id and every packet it sends to
one (the station's heartbeat to every peer counts for each). Rates are per second of vehicle time
since the aircraft was first heard. No I/O here.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Rates:
    """Bytes per second of vehicle time of one aircraft: `up` from it, `down` to it."""

    up: float
    down: float


class Traffic:
    """Byte counters per system id; `received` runs for every packet, so it only adds."""

    def __init__(self) -> None:
        self.up: defaultdict[int, int] = defaultdict(int)
        self.down: defaultdict[int, int] = defaultdict(int)
        self.first: dict[int, float] = {}

    def received(self, sysid: int, size: int, seen: float) -> None:
        """`size` bytes from `sysid` at mission time `seen` (s)."""
        self.up[sysid] += size
        if sysid not in self.first:
            self.first[sysid] = seen

    def sent(self, sysid: int, size: int) -> None:
        """`size` bytes sent to `sysid`."""
        self.down[sysid] += size

    def rates(self, now: float, ids) -> dict[int, Rates]:
        """Rates of the aircraft `ids` from their first packet to mission time `now` (s); an
        aircraft heard for under a second is left out (its rate would mean nothing)."""
        out = {}
        for sysid in ids:
            span = now - self.first.get(sysid, now)
            if span >= 1.0:
                out[sysid] = Rates(self.up[sysid] / span, self.down[sysid] / span)
        return out


def medians(rates: dict[int, Rates]) -> Rates:
    """The median up and down rate over aircraft (NaN for none)."""
    if not rates:
        return Rates(float("nan"), float("nan"))
    up = np.median([r.up for r in rates.values()])
    down = np.median([r.down for r in rates.values()])
    return Rates(float(up), float(down))
