"""MAVLink 2 signing: the key file, the station's check of what it receives (over a real UDP
socket on 127.0.0.1), its timestamp across runs, and the fake autopilot's rules (ArduPilot's
GCS_Signing)."""

from __future__ import annotations

import base64
import socket
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from fakes.signing import AutopilotSigning
from fleet.link.endpoint import Endpoint, open_endpoint
from fleet.link.pinning import Pins
from fleet.link.signing import (
    KeyFileError,
    LinkSigning,
    Signing,
    TimestampStore,
    load_key,
    now_stamp,
)
from fleet.link.state import VehicleState

KEY = bytes(range(32))
OTHER = bytes(range(1, 33))


def signer(key: bytes, sysid: int = 1, link_id: int = 0, stamp: int | None = None):
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
    mav.signing.secret_key, mav.signing.sign_outgoing = key, True
    mav.signing.link_id = link_id
    mav.signing.timestamp = now_stamp() if stamp is None else stamp
    return mav


def heartbeat(mav) -> bytes:
    return mav.heartbeat_encode(M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                M.MAV_STATE_ACTIVE).pack(mav)


@pytest.mark.parametrize("form", [KEY.hex(), KEY.hex().upper(), base64.b64encode(KEY).decode(),
                                  " ".join(KEY.hex()[i:i + 8] for i in range(0, 64, 8)) + "\n"])
def test_a_key_file_holds_hex_or_base64(tmp_path, form):
    path = tmp_path / "key"
    path.write_text(form)
    assert load_key(path) == KEY


@pytest.mark.parametrize("text", ["", KEY.hex()[:-2], "zz" * 32, base64.b64encode(KEY[:31])
                                  .decode(), "ab" * 40])
def test_a_bad_key_file_is_one_line_naming_the_file_not_its_content(tmp_path, text):
    path = tmp_path / "key"
    path.write_text(text)
    with pytest.raises(KeyFileError) as err:
        load_key(path)
    message = str(err.value)
    assert str(path) in message and "\n" not in message
    assert not text or text not in message
    with pytest.raises(KeyFileError, match="no such signing key file"):
        load_key(tmp_path / "missing")


class Wire:
    """A signed udpin endpoint on 127.0.0.1 and a sender socket."""

    def __init__(self, require: bool) -> None:
        self.ep = udpin()
        nowhere = Path("/nonexistent/fleet-test")  # these stores keep nothing
        self.link = LinkSigning(KEY, require=require, store=TimestampStore(KEY, nowhere))
        self.ep.sign(self.link.signing_for(0))
        self.port = self.ep.sock.getsockname()[1]
        self.out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.out.bind(("127.0.0.1", 0))

    def exchange(self, *datagrams: bytes) -> list:
        for data in datagrams:
            self.out.sendto(data, ("127.0.0.1", self.port))
        time.sleep(0.05)
        return [msg for msg, _ in self.ep.receive()]

    def close(self) -> None:
        self.ep.close()
        self.out.close()


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def udpin() -> Endpoint:
    return open_endpoint(f"udpin:127.0.0.1:{free_port()}")


def test_signed_packets_pass_and_wrong_keys_replays_and_unsigned_ones_are_dropped_and_counted():
    wire = Wire(require=True)
    try:
        good = heartbeat(signer(KEY))
        got = wire.exchange(good)
        assert [m.get_type() for m in got] == ["HEARTBEAT"] and got[0].get_signed()
        # the same bytes again (a replay), a wrong key, no signature: all dropped, counted
        wrong = heartbeat(signer(OTHER))
        unsigned = heartbeat(M.MAVLink(None, srcSystem=1, srcComponent=1))
        assert wire.exchange(good, wrong, unsigned) == []
        assert (wire.ep.bad_signatures, wire.ep.unsigned_dropped, wire.ep.bad_packets) == (2, 1, 0)
        # a new stream a minute old is stale; a fresh one from another link id is fine
        stale = heartbeat(signer(KEY, link_id=3, stamp=now_stamp() - 61 * 100_000))
        fresh = heartbeat(signer(KEY, link_id=4))
        assert [m.get_signed() for m in wire.exchange(stale, fresh)] == [True]
        assert wire.ep.bad_signatures == 3
    finally:
        wire.close()


def test_a_forged_far_future_timestamp_does_not_lock_the_real_sender_out():
    """pymavlink's own check moves the stream's timestamp before it compares the signature;
    ours does not, so a forger without the key cannot make the real sender's packets stale."""
    wire = Wire(require=True)
    try:
        real = signer(KEY)
        assert len(wire.exchange(heartbeat(real))) == 1
        forged = bytearray(heartbeat(signer(KEY, stamp=now_stamp() + 10**12)))
        forged[-1] ^= 0xFF  # the signature no longer holds
        assert wire.exchange(bytes(forged)) == []
        assert len(wire.exchange(heartbeat(real))) == 1
    finally:
        wire.close()


def test_without_require_unsigned_packets_pass_but_a_bad_signature_never_does():
    wire = Wire(require=False)
    try:
        unsigned = heartbeat(M.MAVLink(None, srcSystem=1, srcComponent=1))
        got = wire.exchange(unsigned, heartbeat(signer(OTHER)), unsigned)
        assert [m.raw for m in got] == [unsigned, unsigned]  # the fast path's Packets
        assert (wire.ep.bad_signatures, wire.ep.unsigned_dropped) == (1, 0)
    finally:
        wire.close()


def test_what_the_station_sends_is_signed_and_its_timestamp_never_goes_back(tmp_path):
    store = TimestampStore(KEY, tmp_path)
    future = now_stamp() + 3600 * 100_000  # an earlier run whose clock was an hour ahead
    assert store.save(future) and store.load() == future
    link = LinkSigning(KEY, store=store)
    signing = link.signing_for(2)
    packer = M.MAVLink(None, srcSystem=255, srcComponent=190)
    packer.signing = signing
    first, second = heartbeat(packer), heartbeat(packer)
    stamps = [int.from_bytes(p[-12:-6], "little") for p in (first, second)]
    assert first[2] & M.MAVLINK_IFLAG_SIGNED and first[-13] == 2
    assert future < stamps[0] < stamps[1]
    assert link.save() and store.load() >= stamps[1]
    before = now_stamp()
    assert Signing(KEY).timestamp >= before  # no stored one: the wall clock


def test_a_validly_signed_packet_moves_a_vehicles_route_at_once():
    a, b = udpin(), udpin()
    try:
        pins, events = Pins(), []
        pins.pin(3, a, ("127.0.0.1", 1000))
        s = VehicleState(sysid=3)
        s.seen = 10.0
        assert not pins.accepts(s, 3, b, ("127.0.0.1", 2000), 10.5, events)
        assert pins.accepts(s, 3, b, ("127.0.0.1", 2000), 10.6, events, signed=True)
        assert pins.routes[3].endpoint is b and "a validly signed packet" in events[-1].text
    finally:
        a.close()
        b.close()


def fake_packet(mav, msg):
    data = msg.pack(mav)
    parser = M.MAVLink(None)
    return parser.parse_buffer(data)[0]


def test_a_keyed_fake_autopilot_takes_only_signed_packets_but_radio_status():
    ap, own = AutopilotSigning(), M.MAVLink(None, srcSystem=1, srcComponent=1)
    ap.install(own, KEY, 0)
    gcs, plain = signer(KEY, sysid=255), M.MAVLink(None, srcSystem=255, srcComponent=190)
    mode = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 11, 0, 0, 0, 0, 0)
    radio = M.MAVLink_radio_status_message(200, 180, 50, 0, 0, 0, 0)
    assert ap.accepts(fake_packet(gcs, mode))
    assert not ap.accepts(fake_packet(plain, mode))
    assert not ap.accepts(fake_packet(signer(OTHER, sysid=255), mode))
    assert ap.accepts(fake_packet(plain, radio))
    assert (ap.unsigned_rejected, ap.bad_signatures) == (1, 1)
    # what the autopilot sends is signed; an all-zero key and timestamp turn signing off
    assert heartbeat(own)[2] & M.MAVLINK_IFLAG_SIGNED
    ap.install(own, bytes(32), 0)
    assert not ap.on and ap.accepts(fake_packet(plain, mode))
    assert not heartbeat(own)[2] & M.MAVLINK_IFLAG_SIGNED


MISSION = """
[field]
kind = "gaussian"
centre = [800.0, 600.0]
std = 400.0

[link]
"""


def test_a_missions_link_section_names_the_key_file_relative_to_itself(tmp_path):
    from fleet.errors import MissionError
    from fleet.mission.check import load_mission

    (tmp_path / "k").write_text(KEY.hex())
    path = tmp_path / "m.toml"
    path.write_text(MISSION + 'signing_key_file = "k"\nrequire_signed = true\n')
    m = load_mission(path)
    assert m.signing_key_path == tmp_path / "k" and m.link.require_signed
    for text, says in [('require_signed = true\n', "needs [link] signing_key_file"),
                       ('signing_key_file = "nope"\n', "no such signing key file"),
                       ('enforce_gcs = 1\n', "expected true or false")]:
        path.write_text(MISSION + text)
        with pytest.raises(MissionError, match=r"\[link\]") as err:
            load_mission(path)
        assert says in str(err.value) and "\n" not in str(err.value)
    (tmp_path / "k").write_text("not a key")
    path.write_text(MISSION + 'signing_key_file = "k"\n')
    with pytest.raises(MissionError, match="not a MAVLink signing key"):
        load_mission(path)


def test_a_parameter_set_is_done_when_the_vehicle_reads_it_back():
    from fleet.link.commands import CommandTracker, ParamHandle

    sent = []
    tracker = CommandTracker(lambda h, attempt: sent.append(h.message(1, attempt)), lambda: 9.0)
    key = ParamHandle.key("SYSID_ENFORCE")
    h = tracker.submit(ParamHandle(3, key, (), param="SYSID_ENFORCE", value=1.0))
    assert sent[0].get_type() == "PARAM_SET" and sent[0].param_id == "SYSID_ENFORCE"
    assert tracker.on_param(3, "SYSID_MYGCS", 1.0) is None and not h.done
    assert tracker.on_param(3, "SYSID_ENFORCE", 1.0) is h and h.ok
    g = tracker.submit(ParamHandle(3, ParamHandle.key("SYSID_MYGCS"), (), param="SYSID_MYGCS",
                                   value=255.0))
    tracker.on_param(3, "SYSID_MYGCS", 254.0)
    assert g.done and not g.ok and "reads 254" in str(g.error)
