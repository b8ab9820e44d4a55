"""Which aircraft may join the swarm: the rule the link applies to every system id it hears.

A heartbeat from a system id not heard before is admitted only if it is an aircraft's
(MAV_TYPE_FIXED_WING, or one of the VTOL types a QuadPlane reports) with an autopilot, the
mission names that system id (when it names any), the endpoint it came on has room (a
`udpout:` or serial link carries one aircraft, a shared `udpin:` as many as the swarm has) and,
once seeking has begun, the mission admits late vehicles. Anything else is refused: its
packets are counted and it is named once, never commanded.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

# ArduPlane reports FIXED_WING, a QuadPlane one of the VTOL types (19-25).
AIRCRAFT = frozenset({mavlink.MAV_TYPE_FIXED_WING, *range(mavlink.MAV_TYPE_VTOL_DUOROTOR,
                                                          mavlink.MAV_TYPE_VTOL_RESERVED5 + 1)})


def type_name(kind: int) -> str:
    """"QUADROTOR" for MAV_TYPE_QUADROTOR, and so on; the number for an unknown type."""
    entry = mavlink.enums["MAV_TYPE"].get(kind)
    return entry.name.removeprefix("MAV_TYPE_") if entry is not None else str(kind)


@dataclass
class AdmitPolicy:
    """Which aircraft may join (see the module docstring).

    Attributes:
        sysids: the system ids the mission names; empty: any.
        capacity: endpoint connection string -> most aircraft admitted on it (absent: any).
        late: whether an aircraft first heard after `closed` is set may join.
        closed: seeking has begun (the station sets it).
    """

    sysids: frozenset[int] = frozenset()
    capacity: dict[str, int] = field(default_factory=dict)
    late: bool = True
    closed: bool = False

    def refusal(self, sysid: int, kind: int, where: str | None, on_endpoint: int) -> str | None:
        """Why the aircraft `sysid` of MAV_TYPE `kind`, first heard on endpoint `where` where
        `on_endpoint` aircraft are admitted already, may not join; None when it may."""
        if kind not in AIRCRAFT:
            return f"a {type_name(kind)}, not a fixed-wing aircraft"
        if self.sysids and sysid not in self.sysids:
            return "not named by the mission"
        room = self.capacity.get(where) if where is not None else None
        if room is not None and on_endpoint >= room:
            return f"{where} carries {room} aircraft already"
        if self.closed and not self.late:
            return "late, and the mission admits no late vehicles"
        return None
