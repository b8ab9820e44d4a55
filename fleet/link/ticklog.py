"""The control tick's own record in each network's tlog, so a replay rebuilds the ticks exactly.

Under a link budget the station ticks at the mission's rate on predicted states and sends each
aircraft a command only when it is due (fleet.link.pacing), so the tlog's commands no longer
mark the ticks. At every tick the station therefore writes, into each network's tlog only (it is
never sent), one TUNNEL message (MAVLink common, id 385) from the ground station's system id with
payload_type TICK_PAYLOAD (above 32767: a local experiment, as the message's definition allows),
stamped with the tick's own tlog time. Its payload, little-endian:

    float64 t      mission time of the tick (s, t = 0 the first tick)
    float64 now    the link clock at the tick (s), the clock the commands are paced on
    float64 rate   the link clock's rate (vehicle s per wall s) the reports' ages were scaled by
    32 bytes       bitmap of the network's system ids in the swarm's sums (bit i: system id i)
    32 bytes       bitmap of those flying back into the formation
    float64 x 3    the swarm's wind estimate the tick's prediction flew in: east, north (m/s)
                   and its spread (m/s); NaN before there is one (fleet.core.wind)

A record without the last 24 bytes (a station before wind) reads as still air.

MAVProxy and pymavlink read it as any TUNNEL message; `fleet replay` takes the tick from it,
measures each report's age against its stamp, and fits the commands that follow it (those the
pacing found due) to it.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.link.protocol import GCS_SYSID

TICK_PAYLOAD = 0xF1EE
_HEAD = struct.Struct("<ddd")
_BITMAP = 32  # system ids 0..255
_WIND = struct.Struct("<ddd")
SIZE_CALM = _HEAD.size + 2 * _BITMAP  # the record before wind
SIZE = SIZE_CALM + _WIND.size


@dataclass(frozen=True)
class TickRecord:
    """One tick as the tlog holds it: times, clock rate and the fleet ids it flew."""

    t: float
    now: float
    rate: float
    members: np.ndarray  # fleet ids in the sums
    back: np.ndarray  # fleet ids flying back into the formation
    wind: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))  # m/s ENU (NaN: none)
    wind_spread: float = float("nan")


def _bitmap(sysids: np.ndarray) -> bytes:
    bits = np.zeros(8 * _BITMAP, dtype=np.uint8)
    bits[sysids] = 1
    return np.packbits(bits, bitorder="little").tobytes()


def _ids(data: bytes, offset: int) -> np.ndarray:
    bits = np.unpackbits(np.frombuffer(data, dtype=np.uint8), bitorder="little")
    return np.flatnonzero(bits).astype(int) + offset


def encode(mav, t: float, now: float, rate: float, members: np.ndarray, back: np.ndarray,
           offset: int, wind=(np.nan, np.nan), wind_spread: float = np.nan) -> bytes:
    """The packed TUNNEL packet (by `mav`, a pymavlink MAVLink of system 255) for the fleet ids
    `members` and `back` of the network whose ids start above `offset`, in `wind` (2,) m/s."""
    payload = (_HEAD.pack(t, now, rate) + _bitmap(np.asarray(members, dtype=int) - offset)
               + _bitmap(np.asarray(back, dtype=int) - offset)
               + _WIND.pack(float(wind[0]), float(wind[1]), float(wind_spread)))
    body = list(payload) + [0] * (128 - SIZE)
    return mavlink.MAVLink_tunnel_message(0, 0, TICK_PAYLOAD, SIZE, body).pack(mav)


def decode(msg, offset: int = 0) -> TickRecord | None:
    """The tick a TUNNEL message records (fleet ids offset + system id), None for another."""
    if msg.payload_type != TICK_PAYLOAD or msg.payload_length not in (SIZE, SIZE_CALM):
        return None
    data = bytes(msg.payload[:msg.payload_length])
    t, now, rate = _HEAD.unpack_from(data)
    east, north, spread = (_WIND.unpack_from(data, SIZE_CALM) if len(data) == SIZE
                           else (0.0, 0.0, np.nan))
    return TickRecord(t, now, rate, _ids(data[_HEAD.size:_HEAD.size + _BITMAP], offset),
                      _ids(data[_HEAD.size + _BITMAP:SIZE_CALM], offset),
                      np.array([east, north]), spread)


class TickLog:
    """Writes the tick records of `link` (a fleet.link.link.Link) into its networks' tlogs."""

    def __init__(self, link) -> None:
        self._mav = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=190)
        self._mav.robust_parsing = True
        seen: dict[int, tuple[int, int, object]] = {}
        for ep in link.endpoints:  # a network's system ids are 1..max_sysid above its offset
            if ep.tlog is not None:
                seen.setdefault(id(ep.tlog), (ep.id_offset, ep.max_sysid, ep.tlog))
        self._tlogs = sorted(seen.values(), key=lambda entry: entry[0])

    def write(self, stamp: float, t: float, now: float, rate: float, members: np.ndarray,
              back: np.ndarray, wind=(np.nan, np.nan), wind_spread: float = np.nan) -> None:
        """Record the tick at tlog time `stamp` (s since the epoch) in every network's tlog, in
        the swarm's `wind` estimate (2,) m/s with its spread."""
        members, back = np.asarray(members, dtype=int), np.asarray(back, dtype=int)
        for offset, size, tlog in self._tlogs:
            mine = members[(members > offset) & (members <= offset + size)]
            theirs = back[(back > offset) & (back <= offset + size)]
            tlog.write(encode(self._mav, t, now, rate, mine, theirs, offset, wind, wind_spread),
                       stamp)
