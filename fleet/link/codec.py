"""The MAVLink codec of the link: a fast decoder for the hot messages and a framer for the
turn commands, byte for byte what pymavlink gives.

With N = 200 vehicles each streaming GLOBAL_POSITION_INT and ATTITUDE at 40 Hz, the link would
spend most of its time in pymavlink's general parser. A UDP datagram that is exactly one
unsigned MAVLink 2 packet with a good CRC is judged here (`decode_fast`) into a `Packet`: the
messages the link reads (`FAST_MESSAGES`) are decoded with one struct unpack, those it only logs
and counts keep their raw bytes undecoded. The few the link reads that carry strings or that
commands wait on (`PYMAVLINK_MESSAGES`), signed or MAVLink 1 packets, message ids this dialect
does not know, TCP streams and junk go through pymavlink (`new_parser`). `frame` packs a payload
for the turn commands the station streams every tick, byte for byte what pymavlink's `pack`
gives.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.link.protocol import GCS_COMPID, GCS_SYSID
from fleet.link.signing import SignedParser, Signing

_STX_V2 = 0xFD
_HEADER = struct.Struct("<BBBBBBBHB")  # stx, len, incompat, compat, seq, sys, comp, msgid
_CRC = struct.Struct("<H")
_MCRF4XX = getattr(mavlink, "mcrf4xx", None)  # pymavlink's C CRC (fastcrc), if installed
FAST_MESSAGES = (
    mavlink.MAVLink_global_position_int_message, mavlink.MAVLink_attitude_message,
    mavlink.MAVLink_heartbeat_message, mavlink.MAVLink_vfr_hud_message,
    mavlink.MAVLink_system_time_message, mavlink.MAVLink_extended_sys_state_message,
)
PYMAVLINK_MESSAGES = (
    mavlink.MAVLink_command_ack_message, mavlink.MAVLink_statustext_message,
    mavlink.MAVLink_named_value_float_message, mavlink.MAVLink_param_value_message,
)
# msgid -> (unpacker, CRC extra): the messages decoded here, and those only logged and counted
# (their unpacker's size bounds the payload)
_FAST = {cls.id: (cls.unpacker, cls.crc_extra) for cls in FAST_MESSAGES}
_UNREAD = {cls.id: (cls.unpacker, cls.crc_extra) for cls in mavlink.mavlink_map.values()
           if cls.id not in _FAST and cls not in PYMAVLINK_MESSAGES}
_EXTRA = [bytes((k,)) for k in range(256)]
# msgid -> (unpacker, its payload size, CRC extra byte, whether it is decoded): both in one
# lookup
_JUDGED = {**{k: (u, u.size, _EXTRA[x], False) for k, (u, x) in _UNREAD.items()},
           **{k: (u, u.size, _EXTRA[x], True) for k, (u, x) in _FAST.items()}}


def _mcrf4xx_python(data: bytes, crc: int) -> int:
    x25 = mavlink.x25crc()
    x25.crc = crc
    x25.accumulate(data)
    return x25.crc


_MCRF = _MCRF4XX if _MCRF4XX is not None else _mcrf4xx_python  # (data, crc in) -> crc out


def crc16(data: bytes, crc_extra: int) -> int:
    """MAVLink's CRC-16/MCRF4XX (X.25) of `data` then the message's CRC extra byte, as
    pymavlink computes it."""
    return _MCRF(_EXTRA[crc_extra], _MCRF(data, 0xFFFF))


class Packet(NamedTuple):
    """A packet judged by `decode_fast`.

    msgid: MAVLink message id. sysid, compid: its source. values: the fields in wire order
    (the pymavlink class's ordered_fieldnames) for FAST_MESSAGES, None for a message the link
    does not read. raw: the packet as received.
    """

    msgid: int
    sysid: int
    compid: int
    values: tuple | None
    raw: bytes


_new = tuple.__new__


def decode_fast(data: bytes) -> Packet | None:
    """`data` as a Packet if it is exactly one unsigned MAVLink 2 packet with a good CRC of a
    message the link decodes itself (FAST_MESSAGES) or does not read; else None (pymavlink then
    judges it)."""
    # Runs for every datagram (N vehicles x 80 Hz): the header in one unpack, every check
    # inline, the payload unpacked from the datagram itself unless MAVLink 2 trimmed its
    # trailing zeros.
    size = len(data)
    if size < 13:
        return None
    stx, length, incompat, _, _, sysid, compid, low, high = _HEADER.unpack_from(data)
    if stx != _STX_V2 or incompat or size != length + 12:
        return None
    msgid = low | high << 16
    judged = _JUDGED.get(msgid)
    if judged is None:
        return None
    unpacker, full, extra, decode = judged
    end = size - 2
    if length > full or _MCRF(extra, _MCRF(data[1:end], 0xFFFF)) != (
            data[end] | data[end + 1] << 8):
        return None
    # tuple.__new__ builds the Packet at half the cost of its keyword-checking constructor.
    if not decode:
        return _new(Packet, (msgid, sysid, compid, None, data))
    if length == full:
        return _new(Packet, (msgid, sysid, compid, unpacker.unpack_from(data, 10), data))
    payload = data[10:end] + bytes(full - length)
    return _new(Packet, (msgid, sysid, compid, unpacker.unpack(payload), data))


def new_parser(signing: Signing | None = None) -> mavlink.MAVLink:
    """A pymavlink MAVLink 2 codec speaking as the GCS, tolerant of bad input; with `signing`,
    it checks the signature of what it parses and signs what it packs (fleet.link.signing)."""
    if signing is None:
        mav = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
    else:
        mav = SignedParser(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        mav.signing = signing
    mav.robust_parsing = True
    return mav


def frame(cls: type[mavlink.MAVLink_message], payload: bytes, packer: mavlink.MAVLink) -> bytes:
    """An unsigned MAVLink 2 packet of message class `cls` around `payload` (its fields packed
    with `cls.unpacker`), with `packer`'s sequence number and source ids: byte for byte what
    pymavlink's `pack` gives when the packer does not sign."""
    body = payload.rstrip(b"\x00") or payload[:1]
    head = _HEADER.pack(_STX_V2, len(body), 0, 0, packer.seq, packer.srcSystem,
                        packer.srcComponent, cls.id & 0xFFFF, cls.id >> 16)
    framed = head + body
    return framed + _CRC.pack(_MCRF(_EXTRA[cls.crc_extra], _MCRF(framed[1:], 0xFFFF)))
