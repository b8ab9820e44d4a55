"""Finding free UDP ports for a fleet of fakes (vehicle i on base_port + 10 i)."""

from __future__ import annotations

import random
import socket


def free_base_port(n: int, host: str = "127.0.0.1", low: int = 20000, high: int = 60000) -> int:
    """A base port P such that P + 10 i is free on `host` for every i < n (each checked by
    binding it). Raises RuntimeError when no such range turns up."""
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
