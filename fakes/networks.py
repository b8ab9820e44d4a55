"""More fakes than one MAVLink network holds: one process per network.

A network carries system ids 1..254 (255 is the ground station's), so `python -m fakes
--vehicles 1000` splits the swarm into networks of --network-size aircraft (250 by default, as
Skybrush does). Each network is a process of its own, so the fakes use every core: the parent
starts one child per network with its own argument list plus ``--network K``, waits for every
child's ready line, prints its own, and passes SIGINT/SIGTERM on.

A child keeps the aircraft of its network: fleet ids offset + 1 .. offset + n, where offset =
K * size, as its system ids 1..n, on ports base_port + 10 (offset + i), so every aircraft has the
port it would have in one process. Per-aircraft options name fleet ids; a child keeps those of
its own aircraft, renumbered, and those that name every aircraft (0). With --gcs HOST:PORT,
network K sends to HOST:PORT + 10 offset, a port in its own block (one shared port would mix
networks' system ids).
"""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import sys
import time
from dataclasses import replace

NETWORK_SIZE = 250
READY_TIMEOUT = 60.0  # wall s for every child to bind its sockets


def split(vehicles: int, size: int) -> list[tuple[int, int]]:
    """(offset, aircraft) of each network: offsets 0, size, 2 size, ..."""
    return [(start, min(size, vehicles - start)) for start in range(0, vehicles, size)]


def keep(specs, offset: int, n: int) -> tuple:
    """The per-aircraft specs (dataclasses with a `sysid`, a fleet id; 0 = every aircraft) of
    the network holding fleet ids offset + 1 .. offset + n, renumbered to its system ids."""
    return tuple(s if s.sysid == 0 else replace(s, sysid=s.sysid - offset)
                 for s in specs if s.sysid == 0 or offset < s.sysid <= offset + n)


def run_networks(argv: list[str], vehicles: int, size: int) -> int:
    """Start one `python -m fakes` per network of `vehicles` (argv plus --network K), wait for
    them all to be ready, say so, and wait for them; SIGINT/SIGTERM stop them all."""
    children: list[subprocess.Popen] = []
    stopping = False

    def stop(signum, frame) -> None:
        nonlocal stopping
        stopping = True
        for child in children:
            if child.poll() is None:
                child.send_signal(signal.SIGTERM)

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    for k, _ in enumerate(split(vehicles, size)):
        children.append(subprocess.Popen([sys.executable, "-m", "fakes", *argv, "--network",
                                          str(k)], stdout=subprocess.PIPE))
    try:
        if not _ready(children):
            stop(None, None)
            print("fakes: a network's process did not start (see the messages above)",
                  file=sys.stderr)
            return 2
        print(f"fakes: ready {vehicles} vehicles", flush=True)
        codes = [child.wait() for child in children]
    finally:
        stop(None, None)
        for child in children:
            child.wait()
    return 0 if stopping or not any(codes) else max(codes)


def _ready(children: list[subprocess.Popen]) -> bool:
    """Whether every child printed its ready line within READY_TIMEOUT; what they print after
    it is dropped, so a full pipe never blocks them."""
    sel = selectors.DefaultSelector()
    waiting = {child.stdout.fileno(): child for child in children}
    buffers = dict.fromkeys(waiting, b"")
    for fd in waiting:
        sel.register(fd, selectors.EVENT_READ)
    deadline = time.monotonic() + READY_TIMEOUT
    try:
        while waiting and time.monotonic() < deadline:
            for key, _ in sel.select(timeout=0.2):
                chunk = os.read(key.fd, 4096)
                buffers[key.fd] += chunk
                if b"fakes: ready" in buffers[key.fd] or not chunk:
                    sel.unregister(key.fd)
                    child = waiting.pop(key.fd)
                    if not chunk:
                        return False
                    _drop_output(child)
            if any(child.poll() is not None for child in waiting.values()):
                return False
        return not waiting
    finally:
        sel.close()


def _drop_output(child: subprocess.Popen) -> None:
    import threading

    def drain() -> None:
        for _ in iter(child.stdout.readline, b""):
            pass

    threading.Thread(target=drain, daemon=True).start()
