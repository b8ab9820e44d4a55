"""The link's fast MAVLink codec agrees with pymavlink byte for byte and field for field."""

from __future__ import annotations

import socket

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.link.endpoint import Endpoint, decode_fast, new_parser

SAT = mavlink.MAVLink_set_attitude_target_message
u32 = st.integers(0, 2**32 - 1)
i32 = st.integers(-(2**31), 2**31 - 1)
i16 = st.integers(-(2**15), 2**15 - 1)
f32 = st.floats(-10.0, 10.0, width=32) | st.just(0.0)


@pytest.fixture(scope="module")
def endpoint():
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield Endpoint("udpout:127.0.0.1:9", sock, ("127.0.0.1", 9), stream=False)
    sock.close()


@settings(max_examples=300, deadline=None)
@given(t=u32, target=st.integers(1, 255), comp=st.integers(0, 255),
       mask=st.sampled_from([198, 195, 0]), q=st.lists(f32, min_size=4, max_size=4),
       yaw_rate=f32, seq=st.integers(0, 255))
def test_hand_packed_attitude_target_is_what_pymavlink_packs(
        endpoint, t, target, comp, mask, q, yaw_rate, seq):
    endpoint.packer.seq = seq
    expected = SAT(t, target, comp, mask, q, 0.0, 0.0, yaw_rate, 0.0).pack(endpoint.packer)
    payload = SAT.unpacker.pack(t, *q, 0.0, 0.0, yaw_rate, 0.0, target, comp, mask)
    assert endpoint.encode(SAT, payload) == expected


@settings(max_examples=200, deadline=None)
@given(kind=st.integers(0, 255), autopilot=st.integers(0, 255), base=st.integers(0, 255),
       custom=u32, status=st.integers(0, 255), seq=st.integers(0, 255))
def test_a_heartbeat_framed_once_for_every_aircraft_is_what_pymavlink_packs(
        endpoint, kind, autopilot, base, custom, status, seq):
    from fleet.link import network

    msg = mavlink.MAVLink_heartbeat_message(kind, autopilot, base, custom, status, 3)
    endpoint.packer.seq = seq
    expected = msg.pack(endpoint.packer)
    assert network.pack(msg, endpoint) == expected
    assert network.pack(msg, endpoint, network.payload(msg)) == expected


def _fields(msg):
    return tuple(getattr(msg, name) for name in msg.ordered_fieldnames)


@settings(max_examples=300, deadline=None)
@given(values=st.tuples(u32, i32, i32, i32, i32, i16, i16, i16, st.integers(0, 65535)),
       sysid=st.integers(1, 254))
def test_fast_decode_of_a_position_matches_pymavlink(values, sysid):
    packet = mavlink.MAVLink_global_position_int_message(*values).pack(
        mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1))
    fast = decode_fast(packet)
    assert fast is not None and (fast.sysid, fast.compid, fast.raw) == (sysid, 1, packet)
    assert fast.values == _fields(new_parser().parse_buffer(packet)[0])


@settings(max_examples=200, deadline=None)
@given(t=u32, angles=st.lists(f32, min_size=6, max_size=6))
def test_fast_decode_of_an_attitude_matches_pymavlink(t, angles):
    packet = mavlink.MAVLink_attitude_message(t, *angles).pack(mavlink.MAVLink(None, 3, 1))
    fast = decode_fast(packet)
    assert fast is not None
    assert fast.values == _fields(new_parser().parse_buffer(packet)[0])


def test_fast_decode_leaves_everything_else_to_pymavlink():
    mav = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
    good = mavlink.MAVLink_attitude_message(1000, 0.1, 0.2, 0.3, 0, 0, 0).pack(mav)
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    assert decode_fast(good) is not None
    assert decode_fast(bytes(bad_crc)) is None
    assert decode_fast(good + good) is None  # two packets in one datagram
    assert decode_fast(good[:-1]) is None
    ack = mavlink.MAVLink_command_ack_message(400, 0, 0, 0, 255, 190).pack(mav)
    assert decode_fast(ack) is None  # commands wait on it: pymavlink decodes it
    assert decode_fast(mavlink.MAVLink_statustext_message(6, b"hello").pack(mav)) is None
    signed = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
    signed.signing.secret_key = bytes(32)
    signed.signing.sign_outgoing = True
    assert decode_fast(mavlink.MAVLink_attitude_message(1, 0.1, 0, 0, 0, 0, 0).pack(signed)) is None
    v1 = mavlink.MAVLink_attitude_message(1, 0.1, 0, 0, 0, 0, 0).pack(mav, force_mavlink1=True)
    assert decode_fast(v1) is None


@settings(max_examples=200, deadline=None)
@given(custom_mode=u32, kind=st.integers(0, 255), autopilot=st.integers(0, 255),
       base_mode=st.integers(0, 255), status=st.integers(0, 255),
       airspeed=f32, groundspeed=f32, unix=st.integers(0, 2**64 - 1), boot=u32)
def test_fast_decode_of_heartbeat_vfr_hud_and_system_time_matches_pymavlink(
        custom_mode, kind, autopilot, base_mode, status, airspeed, groundspeed, unix, boot):
    mav = mavlink.MAVLink(None, srcSystem=9, srcComponent=1)
    for msg in (
        mavlink.MAVLink_heartbeat_message(kind, autopilot, base_mode, custom_mode, status, 3),
        mavlink.MAVLink_vfr_hud_message(airspeed, groundspeed, 90, 40, 100.0, -1.5),
        mavlink.MAVLink_system_time_message(unix, boot),
    ):
        packet = msg.pack(mav)
        fast = decode_fast(packet)
        assert fast is not None and (fast.msgid, fast.sysid) == (msg.id, 9)
        assert fast.values == _fields(new_parser().parse_buffer(packet)[0])


def test_messages_the_link_does_not_read_are_checked_but_not_decoded():
    mav = mavlink.MAVLink(None, srcSystem=4, srcComponent=1)
    packet = mavlink.MAVLink_sys_status_message(0, 0, 0, 500, 12000, -1, -1, 0, 0, 0, 0, 0, 0
                                                ).pack(mav)
    fast = decode_fast(packet)
    assert fast is not None and fast.values is None
    assert (fast.msgid, fast.sysid, fast.raw) == (mavlink.MAVLINK_MSG_ID_SYS_STATUS, 4, packet)
    bad = bytearray(packet)
    bad[-2] ^= 0x01
    assert decode_fast(bytes(bad)) is None  # a bad CRC is still pymavlink's to count
    unknown = bytearray(packet)
    unknown[7:10] = (60000).to_bytes(3, "little")  # no such message in the dialect
    assert decode_fast(bytes(unknown)) is None
