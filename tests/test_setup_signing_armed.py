"""SETUP_SIGNING as ArduPilot takes it: refused while armed, with a STATUSTEXT saying so
(GCS_MAVLINK::handle_setup_signing, since ArduPilot PR 10311), and never from a MAVLink 1 frame
(its message id, 256, has no MAVLink 1 form). Before, the fakes took a key from anyone in
flight, and a stray SETUP_SIGNING locked their own station out.

Real `python -m fakes` processes over UDP on 127.0.0.1; the station is a pymavlink client."""

from __future__ import annotations

import struct

import pytest
from fakes_util import Client, fakes
from pymavlink.dialects.v20 import ardupilotmega as mavlink

# Live: real processes or sockets on 127.0.0.1, on their clocks (run one at a time).
pytestmark = pytest.mark.e2e

M = mavlink
KEY = bytes(range(1, 33))
REFUSAL = "ERROR: Won't setup signing when armed"
SETUP_SIGNING_LEN = 42  # bytes: initial_timestamp, target system and component, secret_key


def setup_signing(client: Client, key: bytes = KEY, stamp: int = 1 << 40) -> None:
    """An unsigned MAVLink 2 SETUP_SIGNING from the station (255/190) to the client's vehicle."""
    msg = M.MAVLink_setup_signing_message(client.target, 1, list(key), stamp)
    client.conn.write(msg.pack(M.MAVLink(None, srcSystem=255, srcComponent=190)))


def answers_unsigned(client: Client) -> bool:
    """Whether the vehicle still answers an unsigned PARAM_REQUEST_READ, unsigned."""
    for _ in range(3):
        client.mav.param_request_read_send(client.target, 1, b"ROLL_LIMIT_DEG", -1)
        msg = client.recv("PARAM_VALUE", timeout=2.0)
        if msg is not None:
            return not msg.get_signed()
    return False


def signs_its_heartbeats(client: Client) -> bool:
    """Whether the next heartbeat the vehicle sends carries a signature."""
    raw = client.recv("HEARTBEAT", timeout=5.0)
    assert raw is not None, "no heartbeat"
    return bool(raw.get_msgbuf()[2] & M.MAVLINK_IFLAG_SIGNED)


def test_an_armed_fake_refuses_setup_signing_and_says_why():
    with fakes(vehicles=1, speedup=5.0) as (_, base):  # airborne: armed, in LOITER
        client = Client(base)
        try:
            beat = client.recv("HEARTBEAT", timeout=5.0)
            assert beat.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
            setup_signing(client)
            text = client.recv("STATUSTEXT", timeout=5.0, cond=lambda m: "signing" in m.text)
            assert text is not None and text.text == REFUSAL
            assert text.severity == M.MAV_SEVERITY_WARNING
            assert not signs_its_heartbeats(client)
            assert answers_unsigned(client)
        finally:
            client.close()


def test_a_disarmed_fake_takes_the_key_and_signs_from_then_on():
    with fakes("--on-ground", vehicles=1, speedup=5.0) as (_, base):
        client = Client(base)
        try:
            beat = client.recv("HEARTBEAT", timeout=5.0)
            assert not beat.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
            setup_signing(client)
            assert client.recv("HEARTBEAT", timeout=5.0,
                               cond=lambda m: m.get_msgbuf()[2] & M.MAVLINK_IFLAG_SIGNED)
        finally:
            client.close()


def mavlink1_frame(msg, crc_extra: int, sysid: int = 255, compid: int = 190) -> bytes:
    """`msg`'s payload in a MAVLink 1 frame: its message id cut to MAVLink 1's one byte."""
    payload = msg.pack(M.MAVLink(None))[10:-2]  # an unsigned MAVLink 2 packet's payload
    payload = payload + bytes(SETUP_SIGNING_LEN - len(payload))
    header = struct.pack("<BBBBBB", M.PROTOCOL_MARKER_V1, len(payload), 0, sysid, compid,
                         msg.id & 0xFF)
    crc = M.x25crc(header[1:] + payload)
    crc.accumulate(struct.pack("B", crc_extra))
    return header + payload + struct.pack("<H", crc.crc)


@pytest.mark.parametrize("crc_extra", [M.MAVLink_setup_signing_message.crc_extra,
                                       M.MAVLink_heartbeat_message.crc_extra])
def test_a_mavlink1_frame_with_a_setup_signing_payload_installs_no_key(crc_extra):
    """With SETUP_SIGNING's own CRC extra the frame is a HEARTBEAT with a bad CRC; with the
    heartbeat's it is a (long) HEARTBEAT: either way no key is set."""
    with fakes("--on-ground", vehicles=1, speedup=5.0) as (_, base):
        client = Client(base)
        try:
            assert client.recv("HEARTBEAT", timeout=5.0) is not None
            frame = mavlink1_frame(M.MAVLink_setup_signing_message(1, 1, list(KEY), 1 << 40),
                                   crc_extra)
            for _ in range(5):
                client.conn.write(frame)
            assert answers_unsigned(client)
            assert not signs_its_heartbeats(client)
        finally:
            client.close()


def test_fleet_keys_install_names_each_armed_aircraft_that_refused_and_exits_3(
        tmp_path, monkeypatch):
    """Three aircraft on the ground, the second armed: the first and third take the key, the
    second refuses it, and `fleet keys install` says which, why, and what to do."""
    from e2e_util import fleet

    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    key_file = tmp_path / "fleet.key"
    key_file.write_text(KEY.hex() + "\n")
    with fakes("--on-ground", vehicles=3, speedup=5.0) as (_, base):
        client = Client(base + 10, target=2)
        try:
            ack = client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            assert ack.result == M.MAV_RESULT_ACCEPTED
        finally:
            client.close()
        endpoints = [f"udpout:127.0.0.1:{base + 10 * i}" for i in range(3)]
        put = fleet("keys", "install", "--key-file", str(key_file), "--timeout", "5",
                    *endpoints, cwd=tmp_path)
        refused = [line for line in put.stderr.splitlines() if "vehicle 2" in line]
        assert put.returncode == 3, put.stdout + put.stderr
        assert "vehicle 1" in put.stdout and "vehicle 3" in put.stdout
        assert put.stdout.count("signs with it") == 2, put.stdout
        assert len(refused) == 1 and "must be disarmed" in refused[0], put.stderr
        assert REFUSAL in refused[0]
        assert "Traceback" not in put.stderr and KEY.hex() not in put.stdout + put.stderr
        client = Client(base + 10, target=2)
        try:
            assert answers_unsigned(client) and not signs_its_heartbeats(client)
        finally:
            client.close()


@pytest.mark.slow  # over 4 s: make test stays under 3 min
def test_replacing_the_key_of_armed_aircraft_is_refused_and_they_keep_the_old_one(
        tmp_path, monkeypatch):
    """Keyed fakes in flight: SETUP_SIGNING signed with the current key passes their signing
    check but is refused while armed (their refusal, signed with the old key, is not heard on a
    link listening with the new one: the heartbeat's armed flag names why), and a station with
    the old key is still answered."""
    from e2e_util import fleet
    from test_signing_fuzz import KEY as OLD
    from test_signing_fuzz import signed_client, still_serves

    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    (tmp_path / "old.key").write_text(OLD.hex() + "\n")
    (tmp_path / "new.key").write_text(KEY.hex() + "\n")
    with fakes("--signing-key-file", str(tmp_path / "old.key"), vehicles=2, speedup=5.0) as (
            _, base):
        endpoints = [f"udpout:127.0.0.1:{base + 10 * i}" for i in range(2)]
        put = fleet("keys", "install", "--key-file", "new.key", "--current-key-file", "old.key",
                    "--timeout", "3", *endpoints, cwd=tmp_path)
        assert put.returncode == 3, put.stdout + put.stderr
        lines = put.stderr.strip().splitlines()
        assert len(lines) == 2 and all("must be disarmed" in line for line in lines), lines
        for i in range(2):
            client = signed_client(base + 10 * i, target=i + 1)
            try:
                still_serves(client, signed=True)
            finally:
                client.close()
