"""End to end: the default mission on a shared udpin: port under a stream of hostile datagrams
from another client on the machine (the short version of issue 11's 10^5 at 3000/s)."""

from __future__ import annotations

import math
import random
import socket
import threading

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from test_pinning_e2e import fly_on_shared_port

pytestmark = pytest.mark.e2e
ARMED_GUIDED = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
                15)


class Fuzzer(threading.Thread):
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
            for _ in range(10):
                kind, data = self.datagram()
                try:
                    self.sock.sendto(data, ("127.0.0.1", self.port))
                except OSError:
                    continue
                self.sent[kind] = self.sent.get(kind, 0) + 1
                total += 1


def test_the_mission_flies_through_hostile_traffic_and_accounts_for_it(tmp_path):
    """4000 hostile datagrams at 1000/s from the start of seeking on: all sent while the
    station flies (it seeks for some 8 s of wall time at the fakes' 10x)."""
    fuzzer = Fuzzer(0, delay=0.0)
    run = fly_on_shared_port(tmp_path, "hostile", fuzzer)
    sent = fuzzer.sent
    assert run.returncode == 0, run.stdout + run.stderr
    summary = run.manifest["summary"]
    assert sum(sent.values()) == fuzzer.limit, sent
    assert summary["converged"] and summary["vehicles"] == [1, 2, 3, 4, 5], run.stdout
    assert run.stderr.count(" joined (") == 5, run.stderr  # nobody else ever joined
    assert "now heard from" not in run.stderr  # no route moved
    forged = sum(n for k, n in sent.items() if k not in ("junk", "bad crc", "short", "stranger"))
    # Every forged packet for a known vehicle came from a foreign address, a stranger's are
    # strays, what was no MAVLink is undecodable (a junk datagram may hold several bad runs).
    assert sum(summary["foreign"].values()) == forged, (summary["foreign"], sent)
    assert sum(summary["strays"].values()) == sent["stranger"], (summary["strays"], sent)
    assert summary["bad_packets"] >= sent["junk"] + sent["bad crc"] + sent["short"], sent
    assert summary["bad_readings"] == {}  # nothing forged even reached the sanity rules
