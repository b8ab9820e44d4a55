"""The fake autopilot process: N vehicles, their UDP sockets, and one loop on simulation time.

The loop steps the vectorised physics at a fixed 100 Hz of simulation time, emits every message
that has fallen due after each step (a heap ordered by due time), sleeps until the next step is
due in wall time (simulation time runs `speedup` times faster than the wall clock) and then
reads every socket that has data, through one selector. Datagrams are parsed one at a time;
garbage is counted and dropped.
"""

from __future__ import annotations

import errno
import heapq
import logging
import selectors
import socket
import struct
import time
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fakes import aircraft as A
from fakes import telemetry as T
from fakes.faults import (
    Disarm,
    Fault,
    Landed,
    ModeSwitch,
    PowerOn,
    Reboot,
    Reject,
    Schedule,
    Status,
    Text,
    Wild,
)
from fakes.impair import Channel, Links, LinkSpec
from fakes.protocol import Vehicle

log = logging.getLogger("fakes")
STEP_S = 0.01
MAX_STEPS_PER_WAKE = 20


@dataclass(frozen=True)
class Config:
    """Everything the server needs; built by the CLI.

    starts: (N, 4) rows of (east m, north m, alt m above home, heading deg clockwise from North).
    """

    starts: np.ndarray
    base_port: int = 14550
    bind: str = "127.0.0.1"
    gcs: tuple[str, int] | None = None
    home: tuple[float, float, float] = (-35.363261, 149.165230, 584.0)
    speedup: float = 1.0
    seed: int = 0
    airspeed: float = 15.0
    roll_limit_deg: float = 45.0
    roll_tau: float = 0.3
    wind: tuple[float, float] = (0.0, 0.0)
    gust: float = 0.0  # m/s, SIM_WIND_TURB (fakes.wind)
    gust_tau: float = 10.0  # s, the gusts' time constant
    wind_turn: float = 0.0  # degrees a second the wind's direction veers
    field_spec: dict | None = None
    field_noise: float = 0.0
    faults: tuple[Fault, ...] = field(default_factory=tuple)
    rejects: tuple[Reject, ...] = field(default_factory=tuple)
    switches: tuple[ModeSwitch, ...] = field(default_factory=tuple)
    texts: tuple[Text, ...] = field(default_factory=tuple)
    reboots: tuple[Reboot, ...] = field(default_factory=tuple)
    power_ons: tuple[PowerOn, ...] = field(default_factory=tuple)
    wilds: tuple[Wild, ...] = field(default_factory=tuple)
    disarms: tuple[Disarm, ...] = field(default_factory=tuple)
    statuses: tuple[Status, ...] = field(default_factory=tuple)
    landings: tuple[Landed, ...] = field(default_factory=tuple)
    links: tuple[LinkSpec, ...] = field(default_factory=tuple)
    radio: tuple[float, float] | None = None  # the shared channel's bytes/s and buffer bytes
    profile: str = "ardupilot"
    on_ground: bool = False
    guided_slew: bool = True
    signing_key: bytes | None = field(default=None, repr=False)
    sysid_enforce: bool = False
    param_names: str = "4.5"  # which ArduPilot generation's GCS parameters (fakes.params)


class Server:
    """Hosts the fleet: call `open()` to bind every socket, then `run()` until `stop()`."""

    def __init__(self, cfg: Config):
        self.cfg = cfg
        s = np.asarray(cfg.starts, dtype=float)
        self.fleet = A.Fleet(s[:, 0], s[:, 1], s[:, 2], np.radians(s[:, 3]),
                             airborne=not cfg.on_ground, roll_tau=cfg.roll_tau, wind=cfg.wind,
                             profile=cfg.profile, gust=cfg.gust, gust_tau=cfg.gust_tau,
                             wind_turn=cfg.wind_turn, seed=cfg.seed)
        self.fleet.params[:, A.P.INDEX["AIRSPEED_CRUISE"]] = cfg.airspeed
        self.fleet.params[:, A.P.INDEX["ROLL_LIMIT_DEG"]] = cfg.roll_limit_deg
        self.fleet.params[:, A.P.INDEX["SIM_SPEEDUP"]] = cfg.speedup
        if cfg.sysid_enforce:  # the generation's own switch: SYSID_ENFORCE, or MAV_OPTIONS bit 0
            self.fleet.params[:, A.P.INDEX[A.P.GENERATIONS[cfg.param_names][1]]] = 1.0
        self.home = cfg.home
        self.unix_start = time.time()
        self.field = None
        self.rng = np.random.default_rng(cfg.seed)
        if cfg.field_spec is not None:
            from fleet.core.fields import from_description

            self.field = from_description(cfg.field_spec)
        self.vehicles = [Vehicle(self, i, cfg.gcs) for i in range(self.fleet.n)]
        self.schedule = Schedule(cfg.faults, cfg.switches, cfg.texts, cfg.reboots,
                                 cfg.power_ons, cfg.wilds, cfg.disarms, cfg.statuses,
                                 cfg.landings)
        self.status: list[int | None] = [None] * self.fleet.n  # MAV_STATE a fault imposes
        self.landed = [False] * self.fleet.n  # a fault's land detector says it is down
        shared = Channel(*cfg.radio) if cfg.radio is not None else None
        self.links = Links(cfg.links, self.fleet.n, np.random.default_rng(cfg.seed + 7919),
                           shared)
        self.boot_time = np.zeros(self.fleet.n)  # sim time each autopilot booted
        self.sockets: list[socket.socket] = []
        self.selector = selectors.DefaultSelector()
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.heap: list[tuple[float, int, int, int, int]] = []
        self.gen: dict[tuple[int, int], int] = {}
        self.silent = np.zeros(self.fleet.n, dtype=bool)
        self.snap: T.Snapshot | None = None
        self.counter = 0
        self.garbage = 0
        self.sent = 0
        self.send_errors = 0
        self.running = False

    @property
    def t(self) -> float:
        """Simulation time, seconds since the fakes started."""
        return self.fleet.t

    def uptime(self, i: int) -> float:
        """Seconds since vehicle i's autopilot booted (its time_boot_ms / 1000)."""
        return self.fleet.t - self.boot_time[i]

    def boot(self, i: int, heartbeat_only: bool) -> None:
        """Vehicle i's autopilot boots now: its clock restarts, it forgets its ground station
        (unless --gcs fixes it) and, after a reset, streams only its heartbeat until asked."""
        v = self.vehicles[i]
        self.boot_time[i] = self.t
        v.peer = self.cfg.gcs
        if heartbeat_only:
            for msgid in list(v.intervals):
                self.set_interval(v, msgid, T.DEFAULT_INTERVAL_S[T.HEARTBEAT]
                                  if msgid == T.HEARTBEAT else None)

    # --- sockets -------------------------------------------------------------------------
    def open(self) -> None:
        """Bind vehicle i's UDP socket on base_port + 10 i and start its default streams."""
        for v in self.vehicles:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
            sock.bind((self.cfg.bind, self.cfg.base_port + 10 * v.i))
            sock.setblocking(False)
            self.sockets.append(sock)
            self.selector.register(sock, selectors.EVENT_READ, v)
            for msgid in v.intervals:
                self.set_interval(v, msgid, v.intervals[msgid])

    def close(self) -> None:
        for sock in self.sockets:
            self.selector.unregister(sock)
            sock.close()
        self.sockets = []

    def send(self, v: Vehicle, msg) -> None:
        """Encode msg with v's own encoder and send it to v's peer (dropped while v is silent)."""
        if v.peer is None or self.silent[v.i]:
            return
        buf = msg.pack(v.mav)
        v.mav.seq = (v.mav.seq + 1) & 0xFF
        for data in self.links.pass_through(self.t, v.i, "down", buf, v.peer):
            self._sendto(v, data, v.peer)

    def _sendto(self, v: Vehicle, data: bytes, peer) -> None:
        try:
            self.sockets[v.i].sendto(data, peer)
            self.sent += 1
        except OSError as exc:  # a full buffer or an unreachable peer drops the packet, as UDP
            if exc.errno not in (errno.EAGAIN, errno.ENOBUFS, errno.ECONNREFUSED, None):
                log.debug("send from sysid %d: %s", v.sysid, exc)
            self.send_errors += 1

    def receive(self, v: Vehicle) -> None:
        """Drain v's socket; each datagram is parsed on its own, garbage counted and dropped."""
        sock = self.sockets[v.i]
        for _ in range(256):
            try:
                data, addr = sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # e.g. ICMP port unreachable reported on the next recv
                continue
            if self.silent[v.i]:
                continue
            for datagram in self.links.pass_through(self.t, v.i, "up", data, addr):
                self._deliver(v, datagram, addr)

    def _deliver(self, v: Vehicle, data: bytes, addr) -> None:
        for msg in self.parse(data):
            self.route(v, msg, addr)

    def deliver_due(self) -> None:
        """Hand on the datagrams the impaired links held that are due now (not while their
        vehicle is silent: a radio that is down drops what was in flight)."""
        for way, i, data, addr in self.links.due(self.t):
            if self.silent[i]:
                continue
            if way == "down":
                self._sendto(self.vehicles[i], data, addr)
            else:
                self._deliver(self.vehicles[i], data, addr)

    def parse(self, data: bytes) -> list:
        p = self.parser
        p.buf, p.buf_index, p.expected_length = bytearray(), 0, mavlink.HEADER_LEN_V1 + 2
        p.have_prefix_error = False
        try:
            msgs = p.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - any undecodable datagram is garbage, never fatal
            self.garbage += 1
            return []
        good = [m for m in msgs if m.get_type() != "BAD_DATA"]
        if len(good) != len(msgs) or (not msgs and data):
            self.garbage += 1
        return good

    def route(self, v: Vehicle, msg, addr) -> None:
        """Deliver msg to its target vehicle: by target_system with --gcs, else only to v.
        The vehicle first judges it as ArduPilot does (`Vehicle.accepts`: signing and
        SYSID_ENFORCE); only a packet it accepts makes its sender the peer it answers."""
        target = getattr(msg, "target_system", 0)
        if target and target != v.sysid:
            if self.cfg.gcs is None or not 1 <= target <= len(self.vehicles):
                if self.cfg.gcs is None and v.accepts(msg):
                    v.peer = addr
                return
            v = self.vehicles[target - 1]
            if self.silent[v.i]:
                return
        if not v.accepts(msg):
            return
        if self.cfg.gcs is None:
            v.peer = addr
        try:
            v.handle(msg)
        except (ValueError, OverflowError, TypeError, struct.error) as exc:
            self.garbage += 1  # a well-formed frame with values no handler can use
            log.debug("sysid %d dropped %s: %s", v.sysid, msg.get_type(), exc)

    # --- streams -------------------------------------------------------------------------
    def set_interval(self, v: Vehicle, msgid: int, seconds: float | None) -> None:
        """Stream msgid from v every `seconds` of sim time (None: stop), first send now."""
        v.intervals[msgid] = seconds
        key = (v.i, msgid)
        gen = self.gen.get(key, 0) + 1
        self.gen[key] = gen
        if seconds is not None and seconds > 0:
            self.counter += 1
            heapq.heappush(self.heap, (self.t, self.counter, v.i, msgid, gen))

    def can_send(self, msgid: int) -> bool:
        """Whether msgid is one the fake can send (NAMED_VALUE_FLOAT needs a field)."""
        return msgid in T.STREAMABLE and (msgid != T.NAMED_VALUE_FLOAT or self.field is not None)

    def send_now(self, v: Vehicle, msgid: int) -> bool:
        """Send one msgid from v now (MAV_CMD_REQUEST_MESSAGE); False if it cannot be sent."""
        if msgid not in T.STREAMABLE:
            return False
        msg = T.build(msgid, v.mav, v.i, self.snapshot(), self)
        if msg is None:
            return False
        self.send(v, msg)
        return True

    def snapshot(self) -> T.Snapshot:
        if self.snap is None:
            self.snap = T.Snapshot(self.fleet, self.home)
        return self.snap

    def emit_due(self) -> None:
        heap, t = self.heap, self.t + 1e-9
        while heap and heap[0][0] <= t:
            due, _, i, msgid, gen = heapq.heappop(heap)
            if self.gen[(i, msgid)] != gen:
                continue
            v = self.vehicles[i]
            seconds = v.intervals[msgid]
            self.counter += 1
            # Next due time from the schedule, not from now, so rates hold exactly on average.
            nxt = due + seconds if due + seconds > self.t - 1.0 else self.t + seconds
            heapq.heappush(heap, (nxt, self.counter, i, msgid, gen))
            if v.peer is None or self.silent[i]:
                continue
            msg = T.build(msgid, v.mav, i, self.snapshot(), self)
            if msg is not None:
                self.send(v, msg)

    def field_value(self, i: int) -> float:
        """Field reading at vehicle i's position, plus Gaussian noise of --field-noise std."""
        point = np.array([self.fleet.east[i], self.fleet.north[i]])
        if getattr(self.field, "reads_altitude", False):  # a plume: at the aircraft's height
            value = float(np.asarray(self.field.value(point, self.fleet.alt[i])))
        else:
            value = float(np.asarray(self.field.value(point)))
        if self.cfg.field_noise > 0:
            value += float(self.rng.normal(0.0, self.cfg.field_noise))
        return value

    # --- main loop -----------------------------------------------------------------------
    def step(self) -> None:
        """One physics step, then faults and due messages."""
        self.fleet.step(STEP_S)
        self.snap = None
        self.schedule.apply(self)
        self.emit_due()
        self.deliver_due()

    def run(self) -> None:
        """Serve until stop(): keep simulation time at speedup x wall time, answer packets."""
        self.running = True
        speedup = self.cfg.speedup
        wall0 = time.monotonic()
        steps = 0
        self.emit_due()
        while self.running:
            target = (time.monotonic() - wall0) * speedup
            n = 0
            while (steps + 1) * STEP_S <= target and n < MAX_STEPS_PER_WAKE:
                self.step()
                steps += 1
                n += 1
            wait = max(0.0, ((steps + 1) * STEP_S - target) / speedup) if n < MAX_STEPS_PER_WAKE \
                else 0.0
            # Sleep to the next step, then read what came: the sockets are polled once per
            # step, as ArduPilot SITL's HAL reads its UARTs in its timer tick and waits on the
            # clock, not on select. A sender then never pays for waking this process.
            if wait > 0.0:
                time.sleep(wait)
            for key, _ in self.selector.select(0.0):
                self.receive(key.data)

    def stop(self) -> None:
        self.running = False

    def refusals(self) -> list[str]:
        """One line per vehicle that refused packets (signing, SYSID_ENFORCE), for the log."""
        lines = []
        for v in self.vehicles:
            s = v.signing
            if s.unsigned_rejected or s.bad_signatures or v.enforced:
                lines.append(f"sysid {v.sysid} refused {s.unsigned_rejected} unsigned and "
                             f"{s.bad_signatures} badly signed packets; ignored {v.enforced} "
                             f"from other system ids (SYSID_ENFORCE)")
        return lines
