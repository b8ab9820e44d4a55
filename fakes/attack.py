"""Hostile MAVLink clients: `python -m fakes.attack --port P` for a ground station,
`python -m fakes.attack --autopilots N --port P` for N autopilots on P, P + 10, ...

`Attack` sends, from one socket on 127.0.0.1 only, a seeded stream of datagrams no station
should believe: junk, bad CRCs, cut-short packets, heartbeats of aircraft nobody named, and
forged heartbeats, positions (wild and sane), attitudes (NaN yaw, time_boot_ms 0xFFFFFFFF),
speeds (inf), clock jumps (time_boot_ms 4294000000) and COMMAND_ACKs for the vehicles 1..5. It
counts what it sent by kind, so a test can check that the station accounted for every one.

`Fuzz` aims at the autopilots instead, at their signing: SETUP_SIGNING with random keys and
timestamps (unsigned, signed with a random key, an all-zero one that would turn signing off),
its payload in a MAVLink 1 frame, junk, bad CRCs and cut-short packets, to any of their system
ids or to all (0), as any sender (255, the station's, too). An autopilot that takes a stray key
refuses its own station from then on; ArduPilot takes none while armed.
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


FUZZ_KINDS = ("setup signing", "signed setup signing", "zero setup signing", "mavlink1",
              "junk", "bad crc", "short")
KEYS_OFFERED = ("setup signing", "signed setup signing", "zero setup signing")
REFUSED = b"Won't setup signing when armed"  # in ArduPilot's STATUSTEXT (fakes.signing)


class Fuzz(threading.Thread):
    """Sends `limit` hostile datagrams (FUZZ_KINDS, seeded) at up to `rate` a second, in turn
    to each of the autopilots on 127.0.0.1 `ports` (system ids 1, 2, ... in order), from one
    socket, and reads what comes back: `refusals` counts the STATUSTEXTs refusing a key.

    Attributes:
        sent: datagrams sent by kind.  unsent: those the socket would not take.
        offered: well-formed SETUP_SIGNING sent to the system id of the port or to all: an
            unkeyed autopilot carries each out, or, armed, refuses it with a STATUSTEXT.
        refusals: replies refusing SETUP_SIGNING.
    """

    BURST = 50  # datagrams between looks at the clock and the replies

    def __init__(self, ports: list[int], limit: int = 100_000, rate: float = 20_000.0,
                 seed: int = 13):
        super().__init__(daemon=True)
        self.ports, self.limit, self.rate = ports, limit, rate
        self.rng = random.Random(seed)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.sent: dict[str, int] = {}
        self.refusals = 0
        self.unsent = 0
        self.offered = 0
        self.stop = threading.Event()

    def setup_signing(self, target: int) -> mavlink.MAVLink_message:
        rng = self.rng
        key = bytes(32) if rng.random() < 0.1 else rng.randbytes(32)
        stamp = rng.choice([0, rng.randint(0, 2**48 - 1), rng.randint(0, 2**64 - 1)])
        return mavlink.MAVLink_setup_signing_message(target, rng.choice([0, 1]), list(key), stamp)

    def packer(self, signed: bool) -> mavlink.MAVLink:
        rng = self.rng
        mav = mavlink.MAVLink(None, srcSystem=rng.choice([255, rng.randint(1, 255)]),
                              srcComponent=rng.choice([190, rng.randint(0, 255)]))
        if signed:
            mav.signing.secret_key, mav.signing.sign_outgoing = rng.randbytes(32), True
            mav.signing.link_id, mav.signing.timestamp = rng.randint(0, 255), rng.randint(
                0, 2**48 - 1)
        return mav

    def datagram(self, target: int) -> tuple[str, bytes]:
        """One hostile datagram; SETUP_SIGNING in it is for system `target` (0: all)."""
        rng = self.rng
        kind = rng.choice(FUZZ_KINDS)
        if kind == "junk":
            return kind, rng.randbytes(rng.randint(1, 280))
        if kind == "zero setup signing":
            msg = mavlink.MAVLink_setup_signing_message(target, 0, [0] * 32, 0)
            return kind, msg.pack(self.packer(False))
        data = bytearray(self.setup_signing(target).pack(
            self.packer(kind == "signed setup signing")))
        if kind == "mavlink1":  # its payload after a MAVLink 1 header: id 256 cut to 0
            payload = bytes(data[10:-2])
            header = bytes([mavlink.PROTOCOL_MARKER_V1, len(payload), data[4], data[5],
                            data[6], 0])
            crc = mavlink.x25crc(header[1:] + payload)
            crc.accumulate(bytes([mavlink.MAVLink_setup_signing_message.crc_extra]))
            return kind, header + payload + crc.crc.to_bytes(2, "little")
        if kind == "short":
            return kind, bytes(data[:rng.randint(1, len(data) - 1)])
        if kind == "bad crc":
            data[10 + data[1]] ^= 0xFF
        return kind, bytes(data)

    def run(self) -> None:
        total, t0 = 0, time.monotonic()
        while total < self.limit and not self.stop.is_set():
            for _ in range(min(self.BURST, self.limit - total)):
                k = total % len(self.ports)
                target = self.rng.choice([0, k + 1, self.rng.randint(1, 255)])
                kind, data = self.datagram(target)
                port = self.ports[k]
                total += 1
                try:
                    self.sock.sendto(data, ("127.0.0.1", port))
                except OSError:  # a full buffer, or an ICMP error of an earlier send
                    self.unsent += 1
                    continue
                self.sent[kind] = self.sent.get(kind, 0) + 1
                if kind in KEYS_OFFERED and target in (0, k + 1):
                    self.offered += 1
            self.read_replies()
            ahead = total / self.rate - (time.monotonic() - t0)
            if ahead > 0:
                self.stop.wait(ahead)
        self.read_replies()

    def read_replies(self) -> None:
        while True:
            try:
                data = self.sock.recv(65536)
            except OSError:  # nothing more waiting (or an ICMP error on the last send)
                return
            self.refusals += REFUSED in data


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m fakes.attack", description=__doc__.splitlines()[0])
    ap.add_argument("--port", type=int, required=True,
                    help="the station's UDP port on 127.0.0.1 (with --autopilots, the first "
                    "autopilot's)")
    ap.add_argument("--autopilots", type=int, default=0, metavar="N",
                    help="fuzz the signing of N autopilots on ports PORT, PORT + 10, ... "
                    "instead (fakes.attack.Fuzz)")
    ap.add_argument("--rate", type=float, default=1000.0, help="datagrams a second")
    ap.add_argument("--count", type=int, default=4000, help="datagrams in all")
    args = ap.parse_args(argv)
    last = args.port + 10 * max(args.autopilots - 1, 0)
    if not (args.port >= 1 and last <= 65535) or args.rate <= 0 or args.count < 0 or (
            args.autopilots < 0):
        ap.error("--port must be 1..65535 (and the last autopilot's too), --rate positive, "
                 "--count and --autopilots at least 0")
    if args.autopilots:
        attack = Fuzz([args.port + 10 * i for i in range(args.autopilots)], args.count,
                      args.rate)
    else:
        attack = Attack(args.port, 0.0, args.rate, args.count)
    t0 = time.monotonic()
    attack.start()
    try:
        attack.join()
    except KeyboardInterrupt:
        attack.stop.set()
        attack.join()
    sent = ", ".join(f"{k} {n}" for k, n in sorted(attack.sent.items()))
    refused = (f"; {attack.offered} keys offered, {attack.refusals} refused"
               if args.autopilots else "")
    print(f"sent {sum(attack.sent.values())} in {time.monotonic() - t0:.1f} s: {sent}{refused}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
