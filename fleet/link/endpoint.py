"""MAVLink endpoints: non-blocking sockets, each with its own pymavlink parser state.

Connection strings (as pymavlink/MAVProxy spell them):

- ``udpout:HOST:PORT`` - we send to HOST:PORT from an ephemeral port; the vehicle answers there
  (our fakes, SITL ``--out``).
- ``udpin:ADDR:PORT`` - we bind ADDR:PORT and learn each vehicle's address from its packets; one
  such port may carry many vehicles (demultiplexed by system id upstream).
- ``tcp:HOST:PORT`` - a TCP client (SITL's 5760).

Every source address gets its own parser, so garbage from one vehicle never desynchronises
another. Bad packets (CRC errors, junk) are counted per source and dropped. A datagram that is
one good unsigned MAVLink 2 packet takes the codec's fast path (`fleet.link.codec`) instead.

On a signed link (`Endpoint.sign`) every parser checks signatures (fleet.link.signing): a
packet badly signed, replayed or, when signing is required, unsigned is dropped and counted
(`bad_signatures`, `unsigned_dropped`), and everything sent is signed.
"""

from __future__ import annotations

import contextlib
import select
import selectors
import socket
from typing import NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.errors import LinkError
from fleet.link.codec import Packet, decode_fast, frame, new_parser
from fleet.link.signing import REJECTED_SIGNATURE, Signing

Address = tuple[str, int] | None


# Junk and bad CRCs come out of pymavlink's robust parser as BAD_DATA; a message id this
# dialect does not know (UNKNOWN_<id>) has no CRC extra to check it by, so it is dropped too.
_DROPPED = frozenset({"BAD_DATA"})


KINDS = ("udpout", "udpin", "tcp")


def parse_endpoint(spec: str) -> tuple[str, str, int]:
    """(kind, host, port) of a connection string; LinkError naming it when it is not one."""
    try:
        kind, host, port = spec.split(":")
        number = int(port)
    except ValueError:
        raise LinkError(
            f"endpoint {spec!r}: expected udpout:HOST:PORT, udpin:ADDR:PORT or tcp:HOST:PORT"
        ) from None
    if kind not in KINDS:
        raise LinkError(f"endpoint {spec!r}: unknown kind {kind!r} (use udpout, udpin or tcp)")
    if not host or any(c.isspace() for c in host):
        raise LinkError(f"endpoint {spec!r}: no host")
    if not 1 <= number <= 65535:
        raise LinkError(f"endpoint {spec!r}: port {number} is not in 1..65535")
    return kind, host, number


class Endpoint:
    """One socket and the parsers of the sources heard on it.

    Attributes:
        spec: the connection string.
        packets_in: good packets received.
        bad_packets: bad packets and junk chunks dropped, in total.
        bad_by_source: the same per source address.
        closed: True once the peer closed (TCP) or close() was called.
        signing: the link's signing state on this endpoint, None if it does not sign.
        bad_signatures: signed packets dropped: a wrong signature, a replay or a stale stream.
        unsigned_dropped: unsigned packets dropped because signing is required.
        id_offset: its network's id offset: a vehicle on it with system id s is fleet id
            id_offset + s (DESIGN.md, Scale and link budget).
        tlog: the writer of its network's telemetry log, or None.
        max_sysid: the highest system id its network carries (fleet.link.network.Network).
    """

    # Reads per receive() call: up to max_reads, so one flooding socket cannot starve the
    # others. A udpout socket (one vehicle, ~80 datagrams a second) takes one datagram: when
    # ready it seldom holds more, the level-triggered selector reports it again if it does, and
    # the failed read that would find it empty costs as much as the parse. A udpin socket
    # (many vehicles) and a TCP stream are drained.
    max_reads = 2000

    def __init__(self, spec: str, sock: socket.socket, peer: Address, stream: bool) -> None:
        self.spec = spec
        self.sock = sock
        self.peer = peer
        self.stream = stream
        self.packer = new_parser()
        self.packets_in = 0
        self.bad_packets = 0
        self.bad_by_source: dict[Address, int] = {}
        self.closed = False
        self.signing: Signing | None = None
        self.signs = False  # outgoing packets are signed: pack them with pymavlink, not encode
        self.bad_signatures = 0
        self.unsigned_dropped = 0
        self.id_offset = 0
        self.max_sysid = 254
        self.tlog = None
        self._fast = True  # the codec's fast path takes unsigned packets (not when refused)
        self._parsers: dict[Address, mavlink.MAVLink] = {}
        self._out = bytearray()
        self._reads = 1 if peer is not None and not stream else self.max_reads

    def sign(self, signing: Signing) -> None:
        """Sign everything sent from now on and check the signature of everything received
        (unsigned packets are dropped too if `signing.require`)."""
        self.signing = signing
        self.signs = True
        self.packer = new_parser(signing)
        self._parsers = {addr: new_parser(signing) for addr in self._parsers}
        self._fast = not signing.require

    def fileno(self) -> int:
        """The socket's file descriptor."""
        return self.sock.fileno()

    def receive(self) -> list[tuple[mavlink.MAVLink_message | Packet, Address]]:
        """Read what is available now (one datagram on udpout, else up to max_reads); return
        the good messages (pymavlink messages, or Packets from the fast path) with their source
        address."""
        good: list[tuple[mavlink.MAVLink_message | Packet, Address]] = []
        if self.stream:  # a TCP chunk need not start at a packet: all of it is pymavlink's
            for _ in range(self._reads):
                try:
                    data = self.sock.recv(65536)
                except (BlockingIOError, InterruptedError):
                    break
                except ConnectionRefusedError:
                    continue
                except OSError:
                    self.closed = True
                    break
                if not data:
                    self.closed = True
                    break
                self._parse(data, self.peer, good)
            return good
        recv, fast, parsers = self.sock.recvfrom, self._fast, self._parsers
        track = self.peer is None  # its sources are known_sources (udpout: only the peer)
        for _ in range(self._reads):
            try:
                data, addr = recv(65536)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:
                # ICMP port unreachable from a udpout peer that is not up (yet): not data.
                continue
            except OSError:
                self.closed = True
                break
            # The fast path inline (N vehicles x 80 Hz): a datagram of one good unsigned packet.
            packet = decode_fast(data) if fast else None
            if packet is None:
                self._parse(data, addr, good)
                continue
            if track and addr not in parsers:  # a new source
                parsers[addr] = new_parser(self.signing)
            good.append((packet, addr))
            self.packets_in += 1
        return good

    def _parse(self, data: bytes, addr: Address, good: list) -> None:
        """pymavlink's judgement of `data` from `addr`: what the fast path does not take."""
        parser = self._parsers.get(addr)
        if parser is None:
            parser = self._parsers[addr] = new_parser(self.signing)
        bad = 0
        try:
            msgs = parser.parse_buffer(data) or ()
        except Exception:  # noqa: BLE001 - any parser failure is a bad packet, never a crash
            msgs = ()
            bad += 1
            self._parsers[addr] = parser = new_parser(self.signing)
        for msg in msgs:
            if getattr(msg, "reason", None) == REJECTED_SIGNATURE:
                if msg.get_msgbuf()[2] & mavlink.MAVLINK_IFLAG_SIGNED:
                    self.bad_signatures += 1
                else:
                    self.unsigned_dropped += 1
            elif msg.get_type() in _DROPPED or isinstance(msg, mavlink.MAVLink_unknown):
                bad += 1
            else:
                good.append((msg, addr))
                self.packets_in += 1
        if not self.stream and parser.buf_len():
            # A datagram holds whole packets: leftover bytes are junk that would otherwise
            # swallow the start of the next datagram.
            bad += 1
            parser.buf = bytearray()
            parser.buf_index = 0
            parser.expected_length = mavlink.HEADER_LEN_V1 + 2
        if bad:
            self.bad_packets += bad
            self.bad_by_source[addr] = self.bad_by_source.get(addr, 0) + bad

    def known_sources(self) -> list[Address]:
        """Addresses heard from (the fixed peer for udpout/tcp even before any reply)."""
        if self.peer is not None:
            return [self.peer]
        return list(self._parsers)

    def encode(self, cls: type[mavlink.MAVLink_message], payload: bytes) -> bytes:
        """An unsigned MAVLink 2 packet of message class `cls` around `payload` (its fields
        packed with `cls.unpacker`) from this endpoint's packer (see `fleet.link.codec.frame`;
        only while it does not sign: `signs` is False)."""
        return frame(cls, payload, self.packer)

    def send(self, data: bytes, addr: Address = None) -> bool:
        """Send one packet to `addr` (default: the fixed peer); False if it could not be sent.

        Each packet packed from this endpoint's packer takes the next sequence number, as
        pymavlink's own send does, so a receiver can count what it lost."""
        if self.closed:
            return False
        self.packer.seq = (self.packer.seq + 1) % 256
        try:
            if self.stream:
                self._out += data
                self.flush()
            else:
                target = addr if addr is not None else self.peer
                if target is None:
                    return False
                self.sock.sendto(data, target)
        except (BlockingIOError, ConnectionRefusedError):
            return False
        except OSError:
            self.closed = True
            return False
        return True

    def flush(self) -> None:
        """Push buffered TCP output (non-blocking); keeps what the socket would not take."""
        if self._out and not self.closed:
            try:
                sent = self.sock.send(self._out)
            except BlockingIOError:
                return
            except OSError:
                self.closed = True
                return
            del self._out[:sent]

    def close(self) -> None:
        """Close the socket."""
        self.closed = True
        with contextlib.suppress(OSError):
            self.sock.close()


class Route(NamedTuple):
    """Where a vehicle is reached: the endpoint it is heard on and its address there."""

    endpoint: Endpoint
    address: Address


class Readiness:
    """Which endpoints have data to read: epoll where there is one (Linux), the cheapest per
    ready socket with N = 200 of them, else the platform's `selectors` default."""

    def __init__(self) -> None:
        self._epoll = select.epoll() if hasattr(select, "epoll") else None
        self._selector = None if self._epoll is not None else selectors.DefaultSelector()
        self._by_fd: dict[int, Endpoint] = {}

    def register(self, ep: Endpoint) -> None:
        """Watch `ep`'s socket."""
        fd = ep.sock.fileno()
        self._by_fd[fd] = ep
        if self._epoll is not None:
            self._epoll.register(fd, select.EPOLLIN)
        else:
            self._selector.register(fd, selectors.EVENT_READ, ep)

    def unregister(self, ep: Endpoint) -> None:
        """Stop watching `ep` (it is closed, or its peer closed it)."""
        fd = next((k for k, v in self._by_fd.items() if v is ep), None)
        if fd is None:
            return
        del self._by_fd[fd]
        with contextlib.suppress(OSError, KeyError, ValueError):
            if self._epoll is not None:
                self._epoll.unregister(fd)
            else:
                self._selector.unregister(fd)

    def ready(self, timeout: float) -> list[Endpoint]:
        """The endpoints with data, waiting up to `timeout` seconds (0: do not wait)."""
        if self._epoll is not None:
            by_fd = self._by_fd
            return [by_fd[fd] for fd, _ in self._epoll.poll(timeout) if fd in by_fd]
        return [key.data for key, _ in self._selector.select(timeout)]

    def close(self) -> None:
        """Release the poller."""
        (self._epoll or self._selector).close()


def open_endpoint(spec: str, connect_timeout: float = 3.0) -> Endpoint:
    """Open a connection string; raise LinkError naming it when it cannot be opened."""
    kind, host, port = parse_endpoint(spec)
    try:
        if kind == "udpout":
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
            peer = (socket.gethostbyname(host), port)
            sock.setblocking(False)
            return Endpoint(spec, sock, peer, stream=False)
        if kind == "udpin":
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
            sock.bind((host, port))
            sock.setblocking(False)
            return Endpoint(spec, sock, None, stream=False)
        if kind == "tcp":
            sock = socket.create_connection((host, port), timeout=connect_timeout)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.setblocking(False)
            return Endpoint(spec, sock, (host, port), stream=True)
    except (OSError, OverflowError) as exc:
        raise LinkError(f"endpoint {spec!r} cannot be opened: "
                        f"{getattr(exc, 'strerror', None) or exc}") from None
    raise LinkError(f"endpoint {spec!r}: unknown kind {kind!r} (use udpout, udpin or tcp)")
