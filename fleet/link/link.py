"""The station's MAVLink link to every vehicle: one poll loop over all endpoints.

Single-threaded and non-blocking, so N = 200 vehicles cost one readiness poll per burst of
traffic and one parse per packet: `poll()` reads what is available, updates the per-vehicle
states, resolves pending commands, sends the GCS heartbeat (1 Hz of vehicle time) and marks
vehicles lost after 3 s of vehicle time without a packet (`fleet.link.protocol`). A packet is
believed only from the address its vehicle is pinned to (`fleet.link.pinning`), a reading only
if it is sane (`fleet.link.sanity`). Time is the vehicles' time (`fleet.link.clock`). Every
packet received or sent is written to an optional TlogWriter.

Commands are small capabilities over a link: `fleet.link.actions.Action` (modes, arming,
altitude, streams) and `fleet.link.turns.Turns` (each control tick's turn rates), e.g.
``Turns(link, TurnConfig()).send(link.telemetry().ids, omega)`` between ``link.poll(0.01)``s.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence

from fleet.errors import LinkError
from fleet.link import geo, network
from fleet.link.admit import AdmitPolicy
from fleet.link.clock import Clock, VehicleClock
from fleet.link.commands import CommandHandle, CommandTracker, outcome, padded
from fleet.link.endpoint import Endpoint, Readiness, Route, open_endpoint
from fleet.link.inbound import Inbound
from fleet.link.pinning import Pins
from fleet.link.protocol import (
    HEARTBEAT_PERIOD,
    HOUSEKEEPING,
    Roster,
    gcs_heartbeat,
)
from fleet.link.rejections import BadData
from fleet.link.signing import LinkSigning
from fleet.link.snapshot import Telemetry, telemetry
from fleet.link.state import StateUpdater, VehicleState
from fleet.link.tlog import TlogWriter
from fleet.link.traffic import Traffic
from fleet.records import Event, EventKind

# Housekeeping (heartbeats, losses, command time-outs) runs every protocol.HOUSEKEEPING of
# vehicle time, and at least every HOUSEKEEPING_WALL of wall time.
HOUSEKEEPING_WALL = 0.02
DRAIN_ROUNDS = 2  # selects per poll step after the first ready one (see _step)
# After waking for traffic, wait this long (wall s) before reading: telemetry comes in bursts
# (a simulator step, a radio frame), and one pass over a whole burst costs far less than a
# wake-up per datagram. Arrival times are then stamped up to this late.
COALESCE_WALL = 0.002


class Link:
    """MAVLink to a set of vehicle endpoints, as system 255 component 190 (a GCS).

    Args:
        endpoints: connection strings (see fleet.link.endpoint), one per vehicle, or one
            shared ``udpin:`` carrying many.
        origin: (lat, lon) degrees of the mission origin, the ENU frame's centre.
        clock: mission clock; default a VehicleClock fitted to the vehicles' time.
        tlog: writer that receives every packet in and out (of the endpoints `tlogs` leaves
            out).
        command_timeout: seconds of vehicle time to wait for a COMMAND_ACK
            (see fleet.link.commands).
        command_tries: sends in all before a command fails.
        min_wall_timeout: floor of the ACK wait in wall seconds.
        policy: which aircraft may join (fleet.link.admit); default any.
        signing: sign every endpoint with this key (fleet.link.signing); default unsigned.
        command_spacing: seconds of vehicle time between two commands to one vehicle (0:
            none), its link budget's share for commands (fleet.link.budget.command_spacing).
        id_offsets: each endpoint's network id offset (default 0 for all): a vehicle with
            system id s on it is fleet id offset + s, the id it has everywhere past the wire.
            Endpoints of one network share an offset; networks' offsets keep their fleet ids
            apart (fleet.link.network).
        tlogs: id offset -> the writer of that network's telemetry log.
        sysid_limits: each endpoint's highest system id (default 254): a packet claiming a
            higher one is dropped as a stray, since it would name another network's fleet id.

    Attributes:
        clock: the mission clock.  states: fleet id -> VehicleState of every vehicle heard.
        endpoints: the open endpoints.  tlog: the writer, or None.  commands: the tracker.
        foreign: system id -> its packets dropped for coming from another address.
        traffic: bytes read from and sent to each system id (fleet.link.traffic).

    Raises:
        LinkError: an endpoint cannot be opened (every one opened so far is closed again).
    """

    def __init__(self, endpoints: Sequence[str], origin: tuple[float, float],
                 clock: Clock | None = None, tlog: TlogWriter | None = None,
                 command_timeout: float = 0.5, command_tries: int = 3,
                 min_wall_timeout: float = 0.1, policy: AdmitPolicy | None = None,
                 signing: LinkSigning | None = None, id_offsets: Sequence[int] | None = None,
                 tlogs: dict[int, TlogWriter] | None = None, command_spacing: float = 0.0,
                 sysid_limits: Sequence[int] | None = None) -> None:
        if not endpoints:
            raise LinkError("no vehicle endpoints given")
        offsets = list(id_offsets) if id_offsets is not None else [0] * len(endpoints)
        limits = list(sysid_limits) if sysid_limits is not None else [254] * len(endpoints)
        tlogs = tlogs or {}
        self.clock: Clock = clock if clock is not None else VehicleClock()
        self.frame = geo.LocalFrame(*origin)
        self.tlog, self.signing = tlog, signing
        self.roster = Roster(policy)
        self.states: dict[int, VehicleState] = self.roster.states
        self.endpoints: list[Endpoint] = []
        self._pins = Pins()
        self._routes: dict[int, Route] = self._pins.routes  # pinned (fleet.link.pinning)
        self.foreign: dict[int, int] = self._pins.foreign
        self._updater, self._bad = StateUpdater(self.frame), BadData()
        self._events: list[Event] = []
        self.traffic = Traffic()
        self._readiness = Readiness()
        self._command_timeout = command_timeout
        self._min_wall = min_wall_timeout
        self.commands = CommandTracker(
            self._send_command, self._wall_timeout, command_tries,
            spacing=lambda: self.clock.wall_seconds(command_spacing) if command_spacing else 0.0)
        self._inbound = Inbound(self, self._report)
        try:
            for spec, offset, limit in zip(endpoints, offsets, limits, strict=True):
                ep = open_endpoint(spec)
                ep.id_offset, ep.tlog, ep.max_sysid = offset, tlogs.get(offset, tlog), limit
                if signing is not None:
                    ep.sign(signing.signing_for(len(self.endpoints)))
                self.endpoints.append(ep)
                self._readiness.register(ep)
        except LinkError:
            self.close()
            raise
        # Each network's writer once (housekeeping runs every few ms; N endpoints share one).
        self._tlogs = list({id(ep.tlog): ep.tlog for ep in self.endpoints
                            if ep.tlog is not None}.values())
        self._next_heartbeat = self.clock.now()
        self._next_housekeeping = 0.0
        self._housekeeping(time.monotonic())

    def close(self) -> None:
        """Close every socket (the tlog is the caller's to close)."""
        for ep in self.endpoints:
            ep.close()
        self._readiness.close()
        if self.signing is not None:
            self.signing.save()

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def poll(self, timeout: float = 0.0) -> list[Event]:
        """Wait up to `timeout` wall seconds for traffic, read what is available, update
        states, resolve commands, send due heartbeats; return the events since the last poll.

        Returns as soon as anything was read (or at `timeout`), so call it in a loop. After a
        wait that traffic ended it reads the burst COALESCE_WALL later, in one pass.
        """
        self._step(timeout)
        events = self._events[:]  # the list itself is shared with the inbound path
        self._events.clear()
        return events

    def _step(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while True:
            now = time.monotonic()
            until = min(deadline, self._next_housekeeping)
            ready = self._readiness.ready(0.0)
            if not ready and until > now:
                ready = self._readiness.ready(until - now)
                now = time.monotonic()
                if ready and COALESCE_WALL > 0.0:  # woken by traffic: let its burst arrive
                    time.sleep(max(0.0, min(COALESCE_WALL, until - now)))
                    ready = self._readiness.ready(0.0)
                    now = time.monotonic()
            got = False
            # A udpout endpoint gives one datagram per receive(): select again, within a bound.
            for _ in range(DRAIN_ROUNDS):
                if not ready:
                    break
                # Clocks read once per round: per datagram they would cost as much as decoding.
                seen, stamp = self.clock.now(), time.time()
                read, closed = self._inbound.read(ready, now, seen, stamp)
                got |= read
                for ep in closed:
                    self._closed(ep)
                ready = self._readiness.ready(0.0)
                now = time.monotonic()
            if now >= self._next_housekeeping:
                self._housekeeping(now)
            if got or now >= deadline:
                return

    def _closed(self, ep: Endpoint) -> None:
        """A stream endpoint's peer closed it: stop watching it."""
        self._readiness.unregister(ep)
        self._event(EventKind.ENDPOINT, "error", f"endpoint {ep.spec} closed by the vehicle")

    def _housekeeping(self, wall: float) -> None:
        self._next_housekeeping = wall + min(
            HOUSEKEEPING_WALL, self.clock.wall_seconds(HOUSEKEEPING)
        )
        now = self.clock.now()
        if now >= self._next_heartbeat:
            self._next_heartbeat += HEARTBEAT_PERIOD
            if self._next_heartbeat <= now:  # fell behind (a long blocking call): no burst
                self._next_heartbeat = now + HEARTBEAT_PERIOD
            self.send(None, gcs_heartbeat())
        self._events.extend(self.roster.expire(now))
        for handle in self.commands.check_timeouts():
            self._report(handle)
        for ep in self.endpoints:
            if ep.stream:
                ep.flush()
        for writer in self._tlogs:
            writer.maybe_flush()
        if self.signing is not None:
            self.signing.maybe_save()

    def _event(self, kind: EventKind, level: str, text: str, vehicle: int | None = None) -> None:
        self._events.append(Event(self.clock.now(), kind, level, text, vehicle))

    def _report(self, handle: CommandHandle | None) -> None:
        if handle is not None and (said := outcome(handle)) is not None:
            self._event(*said, handle.sysid)

    def ids(self, alive_only: bool = True) -> list[int]:
        """Sorted system ids of the vehicles seen (only those alive by default)."""
        return sorted(i for i, s in self.states.items() if s.alive or not alive_only)

    def telemetry(self, ids: Iterable[int] | None = None) -> Telemetry:
        """Arrays of the latest state of `ids` (default: the alive vehicles), in that order."""
        chosen = self.ids() if ids is None else [int(i) for i in ids]
        return telemetry([self.states[i] for i in chosen], self.clock.now())

    def route(self, sysid: int) -> Route | None:
        """Where vehicle `sysid` is reached (its pinned route), None before its heartbeat."""
        return self._routes.get(sysid)

    def silent_endpoints(self) -> list[str]:
        """The connection strings of the endpoints no vehicle has been heard on."""
        heard = {id(route.endpoint) for route in self._routes.values()}
        return [ep.spec for ep in self.endpoints if id(ep) not in heard]

    def wait_for_vehicles(self, count: int, timeout: float) -> list[int]:
        """Poll until `count` vehicles are alive or `timeout` wall s pass; the alive ids."""
        deadline = time.monotonic() + timeout
        while len(self.ids()) < count:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            self._step(min(remaining, 0.05))
        return self.ids()

    def send(self, sysid: int | None, msg) -> bool:
        """Pack and send the pymavlink message `msg` to one vehicle (a fleet id), or to every
        endpoint's peers when sysid is None; False when it reached nobody. A target_system in
        `msg` names the fleet id: it is sent as the system id on the vehicle's network."""
        if sysid is None:
            owners = {route: i for i, route in self._routes.items()}
            targets = [Route(ep, a) for ep in self.endpoints for a in ep.known_sources()]
        elif sysid in self._routes:
            owners, targets = {}, [self._routes[sysid]]
        else:
            return False
        sent = False
        body = network.payload(msg) if msg.id in network.FRAMED else None
        for route in targets:
            sent |= self.transmit(route, network.pack(msg, route.endpoint, body),
                                  sysid=sysid if sysid is not None else owners.get(route))
        return sent

    def transmit(self, route: Route, data: bytes, stamp: float | None = None,
                 sysid: int | None = None) -> bool:
        """Send one packed packet along `route` and log it to the tlog (at `stamp`, seconds
        since the epoch, default now), counted as bytes to `sysid` if given; False if it could
        not be sent."""
        ep = route.endpoint
        if not ep.send(data, route.address):
            return False
        if sysid is not None:
            self.traffic.down[sysid] += len(data)  # Traffic.sent, inline: every turn command
        if ep.tlog is not None:
            ep.tlog.write(data, stamp)
        return True

    def _wall_timeout(self) -> float:
        return max(self.clock.wall_seconds(self._command_timeout), self._min_wall)

    def _send_command(self, h: CommandHandle, attempt: int) -> None:
        s = self.states.get(h.sysid)
        self.send(h.sysid, h.message(s.component if s is not None else 1, attempt))

    def send_command(self, sysid: int, command: int, params: Sequence[float] = (),
                     frame: int | None = None, report: bool = True,
                     fallback: tuple[int, Sequence[float], int | None] | None = None,
                     ) -> CommandHandle:
        """Send a command without waiting; poll() resolves the returned handle.

        Args:
            sysid: target vehicle.
            command: MAV_CMD number.
            params: up to seven parameters (missing ones are 0).
            frame: send as COMMAND_INT in this MAV_FRAME (params 5, 6 are then int32 x, y);
                None sends COMMAND_LONG.
            report: also emit an Event when it is accepted (failures are always reported).
            fallback: (command, params, frame) sent instead if the vehicle answers UNSUPPORTED.
        """
        if fallback is not None:
            fallback = (fallback[0], padded(fallback[1]), fallback[2])
        return self.commands.submit(
            CommandHandle(sysid, command, padded(params), frame, report, fallback))

    def wait(self, handles: Iterable[CommandHandle], raise_errors: bool = True,
             ) -> list[CommandHandle]:
        """Poll until every handle is resolved (bounded: each one times out after its tries).
        Raises CommandRejected, the first failure among `handles`, if `raise_errors`."""
        handles = list(handles)
        while not all(h.done for h in handles):
            self._step(0.02)
        if raise_errors:
            for h in handles:
                h.raise_for_result()
        return handles

    def command(self, sysid: int, command: int, params: Sequence[float] = (),
                frame: int | None = None) -> CommandHandle:
        """Send a command and poll until it is acknowledged. Raises CommandRejected: DENIED,
        FAILED, UNSUPPORTED (etc.) or no ACK after the retries."""
        return self.wait([self.send_command(sysid, command, params, frame)])[0]

