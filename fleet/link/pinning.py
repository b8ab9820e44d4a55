"""Which address each vehicle is believed from: the one it was first heard on, until it falls
silent there.

Any process that can reach the station's sockets can send packets with any system id. A
vehicle's route (endpoint and source address) is fixed by the first heartbeat it is heard
with; packets carrying its system id from anywhere else are dropped, counted per vehicle and
reported once per address, so a second client on the network can neither steer the station's
picture of the vehicle nor move its commands. The route moves only after the pinned address
has been silent for the loss timeout (a vehicle whose radio or router really changed address),
or at once on a validly signed packet of a signed link (only the key's holder can sign), with
an event.
"""

from __future__ import annotations

from fleet.link.endpoint import Address, Endpoint, Route
from fleet.link.protocol import LOST_AFTER
from fleet.link.state import VehicleState
from fleet.records import Event, EventKind


def address_text(addr: Address) -> str:
    """"host:port" of a source address, or "the endpoint's peer" when it has none."""
    return f"{addr[0]}:{addr[1]}" if addr else "the endpoint's peer"


class Pins:
    """The pinned route of every vehicle and the packets refused for coming from elsewhere.

    Attributes:
        routes: system id -> Route it is believed from (and commanded along).
        foreign: system id -> packets with its system id dropped for their address.
    """

    def __init__(self) -> None:
        self.routes: dict[int, Route] = {}
        self.foreign: dict[int, int] = {}
        self._told: set[tuple[int, Address]] = set()

    def accepts(self, s: VehicleState | None, sysid: int, ep: Endpoint, addr: Address,
                seen: float, events: list[Event], signed: bool = False) -> bool:
        """Whether a packet from `sysid` (state `s`, None if never heard) that came on `ep`
        from `addr` at mission time `seen` (`signed`: with a good signature) may be believed;
        events it causes go to `events`. A vehicle not heard yet is pinned by its first
        heartbeat (see `pin`)."""
        route = self.routes.get(sysid)
        if route is None or (route.endpoint is ep and route.address == addr):
            return True
        silent = s is not None and not seen - s.seen < LOST_AFTER  # the pinned address is
        if silent or signed:
            self.routes[sysid] = Route(ep, addr)
            why = (f"silent at {address_text(route.address)} for {seen - s.seen:.1f} s"
                   if silent else "a validly signed packet")
            events.append(Event(seen, EventKind.FOREIGN, "warn", (
                f"vehicle {sysid} now heard from {address_text(addr)} on {ep.spec} ({why})"),
                sysid))
            return True
        self.foreign[sysid] = self.foreign.get(sysid, 0) + 1
        if (sysid, addr) not in self._told:
            self._told.add((sysid, addr))
            events.append(Event(seen, EventKind.FOREIGN, "error", (
                f"packets for vehicle {sysid} from {address_text(addr)} on {ep.spec} ignored: "
                f"it is heard from {address_text(route.address)}"), sysid))
        return False

    def pin(self, sysid: int, ep: Endpoint, addr: Address) -> None:
        """Vehicle `sysid` is heard (a heartbeat believed) from `addr` on `ep`."""
        if sysid not in self.routes:
            self.routes[sysid] = Route(ep, addr)
