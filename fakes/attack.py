"""A hostile MAVLink client for testing a ground station: `python -m fakes.attack --port P`.

It sends, from one socket on 127.0.0.1 only, a seeded stream of datagrams no station should
believe: junk, bad CRCs, cut-short packets, heartbeats of aircraft nobody named, and forged
heartbeats, positions (wild and sane), attitudes (NaN yaw, time_boot_ms 0xFFFFFFFF), speeds
(inf), clock jumps (time_boot_ms 4294000000) and COMMAND_ACKs for the vehicles 1..5. It counts
what it sent by kind, so a test can check that the station accounted for every one.
"""

from __future__ import annotations

import argparse
import math
import random
import socket
import sys
import threading
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

ARMED_GUIDED = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
                15)
NOT_MAVLINK = ("junk", "bad crc", "short")


class Attack(threading.Thread):
    """Sends up to `limit` hostile datagrams to 127.0.0.1:`port` (set before it starts),
    `rate` a second after `delay` wall seconds, from one socket: junk, bad CRCs, cut-short
    packets, heartbeats of unknown aircraft, and forged heartbeats, positions (wild and
    sane), attitudes, speeds, clock jumps and ACKs for the known vehicles 1..5. Seeded: the
    same run every time."""

    def __init__(self, port: int, delay: float, rate: float = 1000.0, limit: int = 4000):
        super().__init__(daemon=True)
        self.port, self.delay, self.rate, self.limit = port, delay, rate, limit
        self.rng = random.Random(11)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sent: dict[str, int] = {}
        self.stop = threading.Event()

    def datagram(self) -> tuple[str, bytes]:
        rng = self.rng
        known = rng.randint(1, 5)
        mav = mavlink.MAVLink(None, srcSystem=known, srcComponent=1)
        forged = {
            "heartbeat": lambda: mav.heartbeat_encode(1, 3, *ARMED_GUIDED, 4),
            "position": lambda: mav.global_position_int_encode(
                rng.randint(0, 2**32 - 1), rng.randint(-2**31, 2**31 - 1),
                rng.randint(-2**31, 2**31 - 1), 0, rng.randint(-2**31, 2**31 - 1), 0, 0, 0, 0),
            "attitude": lambda: mav.attitude_encode(0xFFFFFFFF, 0, 0, math.nan, 0, 0, 0),
            "airspeed": lambda: mav.vfr_hud_encode(math.inf, math.inf, 0, 0, 0, 0),
            "clock": lambda: mav.system_time_encode(0, 4294000000),
            "ack": lambda: mav.command_ack_encode(511, mavlink.MAV_RESULT_FAILED, 0, 0, 255, 190),
        }
        kind = rng.choice(["junk", "bad crc", "short", "stranger", *forged])
        if kind == "junk":
            return kind, rng.randbytes(rng.randint(1, 280))
        if kind == "stranger":
            other = mavlink.MAVLink(None, srcSystem=rng.randint(6, 254), srcComponent=1)
            return kind, other.heartbeat_encode(1, 3, *ARMED_GUIDED, 4).pack(other)
        if kind in ("bad crc", "short"):
            data = bytearray(forged["heartbeat"]().pack(mav))
            if kind == "short":
                return kind, bytes(data[:rng.randint(1, len(data) - 1)])
            data[-1] ^= 0xFF
            return kind, bytes(data)
        return kind, forged[kind]().pack(mav)

    def run(self) -> None:
        if self.stop.wait(self.delay):
            return
        total = 0
        while total < self.limit and not self.stop.wait(1.0 / self.rate * 10):
            for _ in range(min(10, self.limit - total)):
                kind, data = self.datagram()
                try:
                    self.sock.sendto(data, ("127.0.0.1", self.port))
                except OSError:
                    continue
                self.sent[kind] = self.sent.get(kind, 0) + 1
                total += 1

    @property
    def forged(self) -> int:
        """Forged packets for the known vehicles sent so far."""
        return sum(n for k, n in self.sent.items() if k not in (*NOT_MAVLINK, "stranger"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m fakes.attack", description=__doc__.splitlines()[0])
    ap.add_argument("--port", type=int, required=True, help="the station's UDP port on 127.0.0.1")
    ap.add_argument("--rate", type=float, default=1000.0, help="datagrams a second")
    ap.add_argument("--count", type=int, default=4000, help="datagrams in all")
    args = ap.parse_args(argv)
    if not 1 <= args.port <= 65535 or args.rate <= 0 or args.count < 0:
        ap.error("--port must be 1..65535, --rate positive, --count at least 0")
    attack = Attack(args.port, 0.0, args.rate, args.count)
    t0 = time.monotonic()
    attack.start()
    try:
        attack.join()
    except KeyboardInterrupt:
        attack.stop.set()
        attack.join()
    sent = ", ".join(f"{k} {n}" for k, n in sorted(attack.sent.items()))
    print(f"sent {sum(attack.sent.values())} in {time.monotonic() - t0:.1f} s: {sent}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
