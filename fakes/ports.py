"""Finding free UDP ports for a fleet of fakes (vehicle i on base_port + 10 i)."""

from __future__ import annotations

import os
import random
import socket

RANGE_VARIABLE = "FAKES_PORT_RANGE"  # "LOW-HIGH": where to look, e.g. one range per test worker


def free_base_port(n: int, host: str = "127.0.0.1", low: int | None = None,
                   high: int | None = None) -> int:
    """A base port P such that P + 10 i is free on `host` for every i < n (each checked by
    binding it), with low <= P and P + 10 n <= high. Unless given, low and high come from
    $FAKES_PORT_RANGE ("LOW-HIGH"), else 20000 and 60000. Raises RuntimeError when no such
    range turns up."""
    env_low, env_high = map(int, os.environ.get(RANGE_VARIABLE, "20000-60000").split("-"))
    low = env_low if low is None else low
    high = env_high if high is None else high
    for _ in range(200):
        base = random.randrange(low, high - 10 * n, 10)
        socks = []
        try:
            for i in range(n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind((host, base + 10 * i))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError(f"no free range of {n} UDP ports on {host}")
