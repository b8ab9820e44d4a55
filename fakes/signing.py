"""MAVLink 2 signing in a fake autopilot, as ArduPilot's GCS_Signing does it.

An autopilot holds one key and timestamp (ArduPilot keeps them in FRAM, so they outlive a
reboot; here they outlive the fake's resets). With a key, every packet it sends is signed, and a
packet it receives is carried out only if it is signed with the key, newer than the last one of
its stream (link id, system id, component id) and, for a stream not seen before, at most a
minute behind the autopilot's own timestamp. ArduPilot lets two messages through unsigned on a
telemetry port: RADIO_STATUS and RADIO (its accept_unsigned_callback; everything is accepted on
USB, channel 0, which the fakes do not have). SETUP_SIGNING sets the key and the timestamp; an
all-zero key with a zero timestamp turns signing off. Once a key is set, SETUP_SIGNING itself
must come signed with it. While armed it is refused with a STATUSTEXT (`REFUSED_WHILE_ARMED`,
severity WARNING), as ArduPilot has done since 2019 (GCS_MAVLINK::handle_setup_signing, PR
10311): a stray one in flight would lock the aircraft's own station out. It cannot come over
MAVLink 1 at all: its message id, 256, does not fit MAVLink 1's one-byte id, so a MAVLink 1
frame never decodes as SETUP_SIGNING, here as in ArduPilot.

The key is never logged.
"""

from __future__ import annotations

import hashlib
import hmac
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

EPOCH_2015 = 1420070400
UNITS_PER_S = 100_000  # 10 µs
NEW_STREAM_SLACK = 60 * UNITS_PER_S
UNSIGNED_ACCEPTED = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_RADIO})
LINK_ID = 1  # the fakes' UDP socket stands for a telemetry port (SERIAL1, MAVLink channel 1)
KEY_FILE_LIMIT = 1024  # bytes, as the station's (fleet.link.signing)
REFUSED_WHILE_ARMED = "ERROR: Won't setup signing when armed"  # ArduPilot's STATUSTEXT


def read_key(path: str) -> bytes:
    """The 32-byte key in file `path` (64 hex digits, or base64); ValueError naming the file.

    Only a regular file of at most KEY_FILE_LIMIT bytes is read (opened without blocking, so
    a named pipe cannot hang the fakes, and never read past the limit, so /dev/zero cannot fill
    memory)."""
    import base64
    import binascii
    import os
    import stat

    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
    except OSError as exc:
        raise ValueError(f"{path}: cannot open signing key file ({exc.strerror})") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise ValueError(f"{path}: not a regular file; a signing key file is a regular "
                             f"file of at most {KEY_FILE_LIMIT} bytes")
        data = b""
        while len(data) <= KEY_FILE_LIMIT and (chunk := os.read(fd, KEY_FILE_LIMIT + 1)):
            data += chunk
    except OSError as exc:
        raise ValueError(f"{path}: cannot read signing key file ({exc.strerror})") from None
    finally:
        os.close(fd)
    if len(data) > KEY_FILE_LIMIT:
        raise ValueError(f"{path}: larger than the {KEY_FILE_LIMIT}-byte limit of a signing "
                         "key file")
    try:
        body = "".join(data.decode("ascii").split())
    except UnicodeDecodeError:
        body = ""
    if len(body) == 64:
        try:
            return bytes.fromhex(body)
        except ValueError:
            pass
    try:
        key = base64.b64decode(body, validate=True)
    except (binascii.Error, ValueError):
        key = b""
    if len(key) != 32:
        raise ValueError(f"{path}: not a MAVLink signing key (32 bytes, hex or base64)")
    return key


class _Outgoing(mavlink.MAVLinkSigning):
    """pymavlink's signing state for what the autopilot sends, its timestamp kept up with the
    wall clock as ArduPilot keeps it up with GPS time (update_signing_timestamp)."""

    def __init__(self, key: bytes, stamp: int) -> None:
        self._stamp = stamp  # before the base class sets timestamp = 0
        super().__init__()
        self.secret_key, self.link_id, self.sign_outgoing = key, LINK_ID, True

    @property
    def timestamp(self) -> int:
        self._stamp = max(self._stamp, int((time.time() - EPOCH_2015) * UNITS_PER_S))
        return self._stamp

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self._stamp = max(self._stamp, int(value))


class AutopilotSigning:
    """One fake autopilot's key, timestamp and stream table, and what it refused.

    Attributes:
        unsigned_rejected: unsigned packets refused.  bad_signatures: signed packets refused
            (wrong key, replayed, or a stale new stream).
    """

    def __init__(self) -> None:
        self.key: bytes | None = None
        self.outgoing: _Outgoing | None = None
        self.streams: dict[tuple[int, int, int], int] = {}
        self.unsigned_rejected = 0
        self.bad_signatures = 0

    @property
    def on(self) -> bool:
        """Whether signing is on."""
        return self.key is not None

    def install(self, mav: mavlink.MAVLink, key: bytes, stamp: int) -> None:
        """Use `key` from timestamp `stamp` on, signing what `mav` packs (an all-zero key and
        a zero timestamp turn signing off, as SETUP_SIGNING says)."""
        if stamp == 0 and not any(key):
            self.key, self.outgoing = None, None
            mav.signing = mavlink.MAVLinkSigning()
            return
        old = self.outgoing.timestamp if self.outgoing is not None else 0
        self.key = bytes(key)
        self.outgoing = _Outgoing(self.key, max(stamp, old))
        mav.signing = self.outgoing
        self.streams = {}

    def accepts(self, msg) -> bool:
        """Whether a received message may be carried out; refusals are counted."""
        if self.key is None:
            return True
        buf = bytes(msg.get_msgbuf())
        if len(buf) > 13 and buf[0] == mavlink.PROTOCOL_MARKER_V2 and (
                buf[2] & mavlink.MAVLINK_IFLAG_SIGNED):
            if self._verified(buf, msg.get_srcSystem(), msg.get_srcComponent()):
                return True
            if msg.get_msgId() in UNSIGNED_ACCEPTED:
                return True
            self.bad_signatures += 1
            return False
        if msg.get_msgId() in UNSIGNED_ACCEPTED:
            return True
        self.unsigned_rejected += 1
        return False

    def _verified(self, buf: bytes, sysid: int, compid: int) -> bool:
        expected = hashlib.sha256(self.key + buf[:-6]).digest()[:6]
        if not hmac.compare_digest(expected, buf[-6:]):
            return False
        stamp = int.from_bytes(buf[-12:-6], "little")
        stream = (buf[-13], sysid, compid)
        last = self.streams.get(stream)
        if last is not None and stamp <= last:
            return False
        if last is None and stamp + NEW_STREAM_SLACK < self.outgoing.timestamp:
            return False
        self.streams[stream] = stamp
        self.outgoing.timestamp = stamp
        return True
