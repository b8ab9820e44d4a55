"""The link's fast MAVLink codec agrees with pymavlink byte for byte and field for field."""

from __future__ import annotations

import socket

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.link_endpoint import Endpoint, decode_fast, new_parser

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
    assert decode_fast(mavlink.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3).pack(mav)) is None
    signed = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
    signed.signing.secret_key = bytes(32)
    signed.signing.sign_outgoing = True
    assert decode_fast(mavlink.MAVLink_attitude_message(1, 0.1, 0, 0, 0, 0, 0).pack(signed)) is None
    v1 = mavlink.MAVLink_attitude_message(1, 0.1, 0, 0, 0, 0, 0).pack(mav, force_mavlink1=True)
    assert decode_fast(v1) is None
