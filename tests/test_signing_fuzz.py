"""Armed fakes under a UDP fuzz of their signing (fakes.attack.Fuzz: SETUP_SIGNING with random
keys, unsigned, signed with random keys and all-zero, its payload in MAVLink 1 frames, junk, bad
CRCs, cut-short packets) keep answering their own station, and their signing is what it was.
Before, 10^5 such datagrams left every fake taking only packets signed with some stray key:
they refused their station's every packet and it heard nothing it could check.

Real `python -m fakes` processes, real sockets on 127.0.0.1 only; the count is bounded (the full
10^5 is bench/signing_fuzz.py) and nothing is timed: the fuzzer runs to its count, then the
station asks and is answered."""

from __future__ import annotations

import time

import pytest
from fakes_util import Client, fakes
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fakes.attack import Fuzz

# Live: real processes or sockets on 127.0.0.1, on their clocks (run one at a time).
pytestmark = pytest.mark.e2e

M = mavlink
FUZZ_COUNT = 20_000
VEHICLES = 3
KEY = bytes(range(7, 39))
EPOCH_2015 = 1420070400


def signed_client(port: int, target: int) -> Client:
    """A station signing with KEY that believes only packets signed with it. Its codec is
    MAVLink 2 from the start: mavutil's own starts as MAVLink 1 and, on the first MAVLink 2
    packet, is replaced by one that has forgotten its key."""
    client = Client(port, target)
    mav = M.MAVLink(client.conn, srcSystem=255, srcComponent=190)
    mav.robust_parsing = True
    mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.link_id = KEY, True, 1
    mav.signing.timestamp = int((time.time() - EPOCH_2015) * 100_000)
    client.conn.mav = client.mav = mav
    client.conn.first_byte, client.conn.WIRE_PROTOCOL_VERSION = False, "2.0"
    return client


def still_serves(client: Client, signed: bool) -> None:
    """The vehicle answers its station: a parameter read, a position stream it is asked for,
    and heartbeats that say it is armed and are signed as before (or not)."""
    client.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    for _ in range(3):
        client.mav.param_request_read_send(client.target, 1, b"ROLL_LIMIT_DEG", -1)
        value = client.recv("PARAM_VALUE", timeout=2.0)
        if value is not None:
            break
    assert value is not None and value.get_srcSystem() == client.target
    assert value.get_signed() == signed
    client.interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 5.0)
    positions = [client.recv("GLOBAL_POSITION_INT", timeout=5.0) for _ in range(3)]
    assert all(p is not None and p.get_signed() == signed for p in positions)
    beat = client.recv("HEARTBEAT", timeout=5.0)
    assert beat.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert bool(beat.get_msgbuf()[2] & M.MAVLINK_IFLAG_SIGNED) == signed


def fuzz(base: int) -> Fuzz:
    attack = Fuzz([base + 10 * i for i in range(VEHICLES)], FUZZ_COUNT)
    attack.start()
    attack.join()
    assert sum(attack.sent.values()) > 0.9 * FUZZ_COUNT, (attack.sent, attack.unsent)
    return attack


def test_armed_unkeyed_fakes_refuse_every_stray_key_and_keep_answering_their_station():
    with fakes(vehicles=VEHICLES, speedup=5.0) as (_, base):
        clients = [Client(base + 10 * i, target=i + 1) for i in range(VEHICLES)]
        try:
            for client in clients:
                still_serves(client, signed=False)
            attack = fuzz(base)
            assert attack.offered > 0 and attack.refusals > 0, attack.sent
            for client in clients:
                still_serves(client, signed=False)
        finally:
            for client in clients:
                client.close()


def test_armed_keyed_fakes_keep_their_key_and_answer_their_signed_station(tmp_path):
    key_file = tmp_path / "fleet.key"
    key_file.write_text(KEY.hex() + "\n")
    with fakes("--signing-key-file", str(key_file), vehicles=VEHICLES, speedup=5.0) as (
            proc, base):
        clients = [signed_client(base + 10 * i, target=i + 1) for i in range(VEHICLES)]
        try:
            for client in clients:
                still_serves(client, signed=True)
            fuzz(base)
            for client in clients:
                still_serves(client, signed=True)
        finally:
            for client in clients:
                client.close()
    refused = [line for line in proc.stderr.read().splitlines() if "refused" in line]
    assert len(refused) == VEHICLES, refused  # each counted what it refused (fakes.log)
