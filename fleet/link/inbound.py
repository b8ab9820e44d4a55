"""The link's inbound path: each packet read, from the wire to the vehicle states.

Every packet is counted (fleet.link.traffic) and logged to its network's tlog, then believed
only from the address its vehicle is pinned to (fleet.link.pinning), applied by the protocol's
rules (fleet.link.protocol) and, for a reading, only if sane (fleet.link.sanity). From here on a
vehicle is its fleet id: the endpoint's network id offset plus the packet's system id
(fleet.link.network). Fast-path packets (fleet.link.codec) are handled inline: they come at
N vehicles x the position rate.
"""

from __future__ import annotations

from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.link.codec import Packet
from fleet.link.commands import CommandHandle
from fleet.link.endpoint import Address, Endpoint
from fleet.link.protocol import GCS_SYSID, is_vehicle
from fleet.link.state import VehicleState

_HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT


class Inbound:
    """The inbound path of `link` (a fleet.link.link.Link): its states, roster, pins, state
    updater, clock, traffic counters and commands; events go to the link's list, command
    outcomes to `report`."""

    def __init__(self, link, report: Callable[[CommandHandle | None], None]) -> None:
        self.states, self.roster, self.clock = link.states, link.roster, link.clock
        self.pins, self.routes = link._pins, link._routes
        self.updater, self.bad = link._updater, link._bad
        self.traffic, self.commands = link.traffic, link.commands
        self.events = link._events
        self.report = report

    def apply(self, ep: Endpoint, msgs: list, wall: float, seen: float, stamp: float) -> None:
        """The packets `msgs` [(packet or pymavlink message, source address)] read from `ep`
        at the round's times: `wall`, `seen` (mission) and `stamp` (tlog)."""
        tlog, count, offset = ep.tlog, self.traffic.received, ep.id_offset
        self.updater.stamp = int(stamp * 1e6)  # as the tlog stamps them (fleet.link.tlog)
        for msg, addr in msgs:
            if type(msg) is Packet:
                count(msg.sysid + offset, len(msg.raw), seen)
                if tlog is not None:
                    tlog.write(msg.raw, stamp)
                self.fast(ep, addr, msg, seen, wall)
                continue
            raw = bytes(msg.get_msgbuf())
            count(msg.get_srcSystem() + offset, len(raw), seen)
            if tlog is not None:
                tlog.write(raw, stamp)
            self.handle(ep, addr, msg, seen, wall)

    def fast(self, ep: Endpoint, addr: Address, p: Packet, seen: float, wall: float) -> None:
        """A fast-path packet (values None: only counted); the same as _handle does."""
        msgid, sysid = p.msgid, p.sysid + ep.id_offset  # the fleet id from here on
        # Above its network's system ids a packet would claim another network's fleet id: only
        # a ground station's heartbeat (system 255) is heard out, to be named and refused.
        if p.sysid > ep.max_sysid and not (msgid == _HEARTBEAT and p.sysid == GCS_SYSID):
            self.roster.stray(sysid)
            return
        if msgid == _HEARTBEAT:
            self.heartbeat(ep, addr, sysid, p.compid, p.values, seen)
            return
        s = self.states.get(sysid)  # the roster's speaker, inline: 40 Hz x N
        if s is None or s.component != p.compid:
            if s is None:
                self.roster.stray(sysid)
            return
        route = self.routes.get(sysid)  # pinned here: the usual case, inline
        if (route is None or route[0] is not ep or route[1] != addr) and not self.pins.accepts(
                s, sysid, ep, addr, seen, self.events):
            return
        s.packets += 1
        s.seen = seen  # liveness from all traffic
        if not s.alive:
            self.events.append(self.roster.back(seen, s))
        if p.values is not None:
            up = self.updater
            reported = up.apply_fields(s, msgid, p.values, seen, wall)
            if reported is None or up.rejections or s.rebooted:
                self.applied(s, reported, seen, wall)
            else:  # the usual case, inline: the clock's sample
                self.clock.observe(sysid, reported, wall)

    def applied(self, s: VehicleState, reported: float | None, seen: float, wall: float
                 ) -> None:
        """After a reading of `s`: report what was dropped, feed the clock the vehicle time
        `reported` (s), if any, say so if the vehicle rebooted."""
        if self.updater.rejections:
            self.events.extend(self.bad.report(self.updater.rejections, seen))
        if reported is not None:
            self.clock.observe(s.sysid, reported, wall)
            if s.rebooted:
                self.events.append(self.roster.rebooted(seen, s))

    def handle(self, ep: Endpoint, addr: Address, msg, seen: float, wall: float) -> None:
        """A pymavlink message: what the fast path does not take (see fleet.link.codec)."""
        sysid = msg.get_srcSystem() + ep.id_offset  # the fleet id from here on
        if msg.get_srcSystem() > ep.max_sysid and not (
                msg.get_type() == "HEARTBEAT" and msg.type == mavlink.MAV_TYPE_GCS):
            self.roster.stray(sysid)  # another network's fleet id (see fast)
            return
        if not self.pins.accepts(self.states.get(sysid), sysid, ep, addr, seen, self.events,
                                  msg.get_signed()):
            return
        s, events = self.roster.receive(seen, msg, ep.spec, ep.id_offset)
        self.events.extend(events)
        if s is None:
            return
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self.pins.pin(s.sysid, ep, addr)
        elif kind == "COMMAND_ACK":
            if msg.target_system in (0, GCS_SYSID):
                self.report(self.commands.on_ack(s.sysid, msg.command, msg.result))
        elif kind == "PARAM_VALUE":
            self.report(self.commands.on_param(s.sysid, msg.param_id, msg.param_value,
                                                msg.param_type))
        else:
            self.applied(s, self.updater.apply(s, msg, seen, wall), seen, wall)

    def heartbeat(self, ep: Endpoint, addr: Address, sysid: int, compid: int, values: tuple,
                   seen: float) -> None:
        custom_mode, kind, autopilot, base_mode, status = values[:5]  # HEARTBEAT in wire order
        if not is_vehicle(kind, autopilot):
            self.events.extend(self.roster.not_vehicle(seen, sysid, kind, ep.spec))
            return
        if sysid - ep.id_offset > ep.max_sysid:  # an aircraft claiming 255: see fast
            self.roster.stray(sysid)
            return
        if not self.pins.accepts(self.states.get(sysid), sysid, ep, addr, seen, self.events):
            return
        s, events = self.roster.heartbeat(seen, sysid, compid, base_mode, custom_mode, ep.spec,
                                          status, kind)
        self.events.extend(events)
        if s is not None:
            self.pins.pin(sysid, ep, addr)
