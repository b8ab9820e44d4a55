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
_GPI = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
_ATTITUDE = mavlink.MAVLINK_MSG_ID_ATTITUDE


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
        self.reports: list[tuple[int, float]] = []  # the round's (fleet id, vehicle time s)

    def read(self, ready: list[Endpoint], wall: float, seen: float, stamp: float
             ) -> tuple[bool, list[Endpoint]]:
        """Read and apply what the endpoints `ready` have, at the round's times: `wall`,
        `seen` (mission) and `stamp` (tlog). Returns whether anything was read and the stream
        endpoints their peer closed.

        It is long because it runs for every packet, N vehicles x 80 Hz: the fast path's
        handling is inline, in one loop over the round, where each tlog gets the round's
        packets in one write and the clock its reports in one call, both in arrival order."""
        got, closed = False, []
        up, first = self.traffic.up, self.traffic.first
        states, routes, updater, reports = self.states, self.routes, self.updater, self.reports
        updater.stamp = int(stamp * 1e6)  # as the tlog stamps them (fleet.link.tlog)
        tlog, raws = None, []
        for ep in ready:
            msgs = ep.receive()
            if ep.closed and ep.stream:
                closed.append(ep)
            if not msgs:
                continue
            got = True
            if ep.tlog is not tlog:
                if tlog is not None:
                    tlog.write_many(raws, stamp)
                tlog, raws = ep.tlog, []
            offset, top = ep.id_offset, ep.max_sysid
            for msg, addr in msgs:
                if type(msg) is not Packet:
                    raw = bytes(msg.get_msgbuf())
                    self.traffic.received(msg.get_srcSystem() + offset, len(raw), seen)
                    raws.append(raw)
                    if tlog is not None:  # in order with what handling it may send
                        tlog.write_many(raws, stamp)
                    raws = []
                    self.handle(ep, addr, msg, seen, wall)
                    continue
                msgid, sysid, compid, values, raw = msg
                fid = sysid + offset  # the fleet id from here on
                up[fid] += len(raw)
                if fid not in first:
                    first[fid] = seen
                raws.append(raw)
                # Above its network's system ids a packet would claim another network's fleet
                # id: only a ground station's heartbeat (system 255) is heard out, to be named
                # and refused.
                if sysid > top and not (msgid == _HEARTBEAT and sysid == GCS_SYSID):
                    self.roster.stray(fid)
                    continue
                if msgid == _HEARTBEAT:
                    self.heartbeat(ep, addr, fid, compid, values, seen)
                    continue
                s = states.get(fid)  # the roster's speaker, inline
                if s is None or s.component != compid:
                    if s is None:
                        self.roster.stray(fid)
                    continue
                route = routes.get(fid)  # pinned here: the usual case, inline
                if (route is None or route[0] is not ep or route[1] != addr) and not \
                        self.pins.accepts(s, fid, ep, addr, seen, self.events):
                    continue
                s.packets += 1
                s.seen = seen  # liveness from all traffic
                if not s.alive:
                    self.events.append(self.roster.back(seen, s))
                if values is None:
                    continue
                # The two messages that stream fastest, dispatched inline; the usual outcome
                # (nothing dropped, no reboot) is handled here too.
                if msgid == _GPI:
                    reported = updater.position_fields(s, values, seen, wall)
                    if reported is not None and not updater.rejections and not s.rebooted:
                        reports.append((fid, reported))  # the clock's sample
                        continue
                elif msgid == _ATTITUDE:
                    updater.attitude_fields(s, values, seen)
                    if not updater.rejections:
                        continue
                    reported = None
                else:
                    reported = updater.apply_fields(s, msgid, values, seen, wall)
                self.applied(s, reported, seen, wall)
        if tlog is not None and raws:
            tlog.write_many(raws, stamp)
        if reports:
            self.clock.observe_many(reports, wall)
            reports.clear()
        return got, closed

    def applied(self, s: VehicleState, reported: float | None, seen: float, wall: float
                 ) -> None:
        """After a reading of `s`: report what was dropped, feed the clock the vehicle time
        `reported` (s), if any, say so if the vehicle rebooted."""
        if self.updater.rejections:
            self.events.extend(self.bad.report(self.updater.rejections, seen))
        if reported is not None:
            self.reports.append((s.sysid, reported))  # the clock's, at the end of the round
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
