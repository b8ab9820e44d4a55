"""Re-stream a tlog as live MAVLink (like MAVProxy's mavplayback), and pace a replay.

`Pacer` holds each packet back until its tlog timestamp, scaled by a speed factor, comes due on
the wall clock. `UdpStreamer` sends the vehicles' packets (never the ground station's own) to
one UDP address, byte for byte as recorded, so QGroundControl, MAVProxy or `fleet` itself
(any of them listening with ``udpin``) see the old flight as if the aircraft were live.
"""

from __future__ import annotations

import socket
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.errors import FleetError
from fleet.link.protocol import GCS_SYSID


class Pacer:
    """Sleeps so packets come out `speed` times faster than recorded (speed 0: no waiting).

    Args:
        speed: tlog seconds per wall second; 0 or less means as fast as possible.
    """

    def __init__(self, speed: float) -> None:
        self.speed = float(speed)
        self._start: tuple[float, float] | None = None  # (tlog timestamp, wall monotonic)

    def wait(self, ts: float) -> None:
        """Return when the packet stamped `ts` (seconds since the epoch) is due."""
        if self.speed <= 0:
            return
        now = time.monotonic()
        if self._start is None:
            self._start = (ts, now)
            return
        due = self._start[1] + (ts - self._start[0]) / self.speed
        if due > now:
            time.sleep(due - now)


def parse_address(spec: str) -> tuple[str, int]:
    """"udp:HOST:PORT" (or "udpout:HOST:PORT") to (host, port); FleetError otherwise."""
    parts = spec.split(":")
    if len(parts) != 3 or parts[0] not in ("udp", "udpout") or not parts[2].isdigit():
        raise FleetError(f"--to {spec!r}: expected udp:HOST:PORT")
    port = int(parts[2])
    if not 0 < port < 65536:
        raise FleetError(f"--to {spec!r}: port must be in 1..65535")
    try:
        return socket.gethostbyname(parts[1]), port
    except OSError as exc:
        raise FleetError(f"--to {spec!r}: unknown host ({exc})") from None


class UdpStreamer:
    """Sends the vehicles' packets of a tlog to `address` (host, port) over UDP.

    Packets from system 255 or from any system that sent a GCS heartbeat are the ground
    station's and are not sent. Use as a context manager.

    Attributes:
        sent: packets sent.  address: the destination.
    """

    def __init__(self, address: tuple[str, int]) -> None:
        self.address = address
        self.sent = 0
        self._gcs = {GCS_SYSID}
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send(self, msg) -> None:
        """Send one decoded packet as its original bytes, unless it is the station's."""
        src = msg.get_srcSystem()
        if src in self._gcs:
            return
        if msg.get_type() == "HEARTBEAT" and msg.type == mavlink.MAV_TYPE_GCS:
            self._gcs.add(src)
            return
        try:
            self._sock.sendto(bytes(msg.get_msgbuf()), self.address)
        except OSError:  # nobody listening yet (ICMP unreachable) or a full buffer: drop it
            return
        self.sent += 1

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> UdpStreamer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
