"""MAVLink networks and fleet ids: more aircraft than one network's 254 system ids.

A MAVLink network (a radio, a UDP port range, one SITL swarm) holds at most 254 aircraft: system
ids are 8 bits and 255 is the station's. A larger swarm flies on several networks, told apart by
their endpoints, and each network has an id offset, as Skybrush does: a vehicle with system id s
on a network with offset o is fleet id o + s. Past the wire (states, events, the summary, the
recording, run.json) a vehicle is only its fleet id; the system id exists on the wire alone, and
rules keyed by system id (admission, pinning, signing, SYSID_ENFORCE) hold per network because
the fleet ids of two networks never meet.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

MAX_SYSID = 254  # 255 is the ground station's
MAX_FLEET_ID = 1 << 16  # fleet ids, id_offset + system id, fit 16 bits
NETWORK_SIZE = 250  # aircraft a network when a swarm is split, as Skybrush does


@dataclass(frozen=True)
class Network:
    """One MAVLink network of a mission.

    name: how outputs name it ("net1", ...), also its telemetry log's suffix.
    id_offset: added to its system ids to make fleet ids.
    endpoints: its connection strings (fleet.link.endpoint).
    size: the highest system id it carries (MAX_SYSID; a split swarm's network its aircraft):
        a packet claiming a higher one would name another network's fleet id, and is dropped.
    """

    name: str
    id_offset: int
    endpoints: tuple[str, ...]
    size: int = MAX_SYSID

    def fleet_id(self, sysid: int) -> int:
        """The fleet id of system id `sysid` on this network."""
        return self.id_offset + sysid


def split(count: int, size: int = NETWORK_SIZE) -> list[tuple[int, int]]:
    """(id_offset, aircraft) of each network a swarm of `count` is split into, `size` a network
    at most: offsets 0, size, 2 size, ..., so fleet ids run 1..count without a gap."""
    return [(start, min(size, count - start)) for start in range(0, count, size)]


# Messages of plain numeric fields that go to every aircraft (the station's heartbeat, once a
# second to each of a thousand): framed by the codec (fleet.link.codec.frame, byte for byte
# pymavlink's pack) from a payload packed once, when the endpoint does not sign.
FRAMED = frozenset({mavlink.MAVLINK_MSG_ID_HEARTBEAT})


def payload(msg) -> bytes:
    """The packed fields of `msg`, a pymavlink message of plain numeric fields (FRAMED)."""
    return msg.unpacker.pack(*(getattr(msg, f) for f in msg.ordered_fieldnames))


def pack(msg, endpoint, body: bytes | None = None) -> bytes:
    """`msg` (a pymavlink message) packed for `endpoint`, its target_system (a fleet id) turned
    into the system id on the endpoint's network; a broadcast (target 0) stays one. `body`: its
    `payload`, when the caller packed it once for many endpoints."""
    if msg.id in FRAMED and not endpoint.signs:
        return endpoint.encode(type(msg), payload(msg) if body is None else body)
    offset = endpoint.id_offset
    target = getattr(msg, "target_system", 0)
    if not offset or not target:
        return msg.pack(endpoint.packer)
    msg.target_system = target - offset
    try:
        return msg.pack(endpoint.packer)
    finally:
        msg.target_system = target
