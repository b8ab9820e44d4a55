"""MAVLink 2 signing for the station's link: the key, the timestamp, and the check of every
signed packet, as the MAVLink signing spec has them.

A signed packet carries, after its CRC, a link id (1 byte), a timestamp (6 bytes, units of
10 µs since 1 January 2015 GMT) and the first 6 bytes of SHA-256(key + the packet up to and
including the timestamp). The receiver keeps the last timestamp of each stream (link id, system
id, component id): a packet whose timestamp is not newer than its stream's is a replay; a new
stream is accepted only if its timestamp is at most a minute behind the receiver's own.

pymavlink's own check moves a stream's timestamp before it compares the signature, so one
forged packet with a far-future timestamp would lock the real sender out; `SignedParser`
compares the signature first. Every parser of the link shares one `Signing`, so a packet
replayed from another address is as stale as on the address it was first heard from.

The key comes from a file (`load_key`): 64 hexadecimal digits, or the 44-character base64 form
Mission Planner and MAVProxy write, in a regular file of at most KEY_FILE_LIMIT bytes. Anything
else (a named pipe, a device such as /dev/zero, a directory, a large file, other text) is a
`KeyFileError`, a bad argument: one line naming the file, never its content, and no read that
could block or fill memory.
The timestamp never goes back across runs: it is at least the wall clock, and at least the
last one used with this key, which `TimestampStore` keeps on disk.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import hmac
import os
import stat
import time
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.errors import FleetError

KEY_BYTES = 32
KEY_FILE_LIMIT = 1024  # bytes: a key is 64 hex digits or 44 base64 characters, and whitespace
KEY_FORMS = f"{KEY_BYTES} bytes as {2 * KEY_BYTES} hex digits or base64"
EPOCH_2015 = 1420070400  # 1 January 2015 GMT, seconds since the Unix epoch
UNITS_PER_S = 100_000  # the timestamp counts 10 µs
NEW_STREAM_SLACK = 60 * UNITS_PER_S  # a new stream may be a minute behind our timestamp
REJECTED_SIGNATURE = "Invalid signature"  # pymavlink's reason for a packet signing refused


def now_stamp(unix: float | None = None) -> int:
    """The signing timestamp of wall time `unix` (default now): 10 µs units since 2015."""
    t = time.time() if unix is None else unix
    return int((t - EPOCH_2015) * UNITS_PER_S)


class KeyFileError(FleetError):
    """A signing key file that cannot be used (missing, not a regular file, too large, not a
    key): a bad argument, exit status 2. The message names the file, never its content."""


def parse_key(text: str, where: str) -> bytes:
    """The 32-byte key written in `text` (hex or base64); KeyFileError naming `where` otherwise
    (never the text: it may be most of a key)."""
    body = "".join(text.split())
    if not body:
        raise KeyFileError(f"{where}: empty; a signing key file holds {KEY_FORMS} "
                           "(`fleet keys new FILE` writes one)")
    if len(body) == 2 * KEY_BYTES:
        try:
            return bytes.fromhex(body)
        except ValueError:
            pass
    try:
        key = base64.b64decode(body, validate=True)
    except (binascii.Error, ValueError):
        key = b""
    if len(key) == KEY_BYTES:
        return key
    raise KeyFileError(f"{where}: not a MAVLink signing key (expected {KEY_FORMS})")


_FILE_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a named pipe"),
               (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
               (stat.S_ISSOCK, "a socket"))


def load_key(path: str | Path) -> bytes:
    """Read a signing key file; KeyFileError (one line, naming the file) when it cannot be used.

    The file is opened without blocking (a named pipe with no writer would wait for ever) and
    must be a regular file of at most KEY_FILE_LIMIT bytes; at most that much is ever read."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
    except FileNotFoundError:
        raise KeyFileError(f"{path}: no such signing key file") from None
    except OSError as exc:
        raise KeyFileError(f"{path}: cannot open signing key file: {exc.strerror}") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = next((name for test, name in _FILE_KINDS if test(mode)), "not a file")
            raise KeyFileError(f"{path}: not a regular file ({kind}); a signing key file is a "
                               f"regular file of at most {KEY_FILE_LIMIT} bytes")
        data = b""
        while len(data) <= KEY_FILE_LIMIT and (chunk := os.read(fd, KEY_FILE_LIMIT + 1)):
            data += chunk
    except OSError as exc:
        raise KeyFileError(f"{path}: cannot read signing key file: {exc.strerror}") from None
    finally:
        os.close(fd)
    if len(data) > KEY_FILE_LIMIT:
        raise KeyFileError(f"{path}: larger than the {KEY_FILE_LIMIT}-byte limit of a signing "
                           f"key file ({KEY_FORMS})")
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise KeyFileError(f"{path}: not a MAVLink signing key (not ASCII text; expected "
                           f"{KEY_FORMS})") from None
    return parse_key(text, str(path))


def setup_signing(sysid: int, component: int, key: bytes, stamp: int):
    """SETUP_SIGNING giving vehicle `sysid` (its `component`) `key` from timestamp `stamp`."""
    return mavlink.MAVLink_setup_signing_message(sysid, component, list(key), stamp)


def key_id(key: bytes) -> str:
    """A short name of `key` that tells keys apart without giving any of it away."""
    return hashlib.sha256(b"fleet signing key id\0" + key).hexdigest()[:12]


def state_dir() -> Path:
    """Where the station keeps what must outlive a run ($XDG_STATE_HOME/fleet, or
    ~/.local/state/fleet)."""
    base = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"),
                                                            ".local", "state")
    return Path(base) / "fleet"


class TimestampStore:
    """The last signing timestamp used with one key, kept in a file so that the timestamp never
    goes back, even when the clock does (a spec requirement: receivers refuse old timestamps).

    Args:
        key: the key whose timestamp this is (the file is named by `key_id`).
        directory: where the file lives (default `state_dir()`/signing).
    """

    def __init__(self, key: bytes, directory: Path | None = None) -> None:
        folder = directory if directory is not None else state_dir() / "signing"
        self.path = folder / f"{key_id(key)}.timestamp"

    def load(self) -> int:
        """The stored timestamp, 0 if there is none (or it cannot be read)."""
        try:
            return max(int(self.path.read_text(encoding="ascii").strip()), 0)
        except (OSError, ValueError):
            return 0

    def save(self, stamp: int) -> bool:
        """Keep `stamp` (atomically); False if it could not be written."""
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.path.with_suffix(".tmp")
            tmp.write_text(f"{stamp}\n", encoding="ascii")
            os.replace(tmp, self.path)
        except OSError:
            return False
        return True


class Signing(mavlink.MAVLinkSigning):
    """pymavlink's signing state with a timestamp that is never behind the wall clock: the
    packer adds one per packet, as pymavlink does, and reading it catches up with now.

    Args:
        key: the 32-byte secret key.  link_id: this link's id in the packets it signs.
        floor: a timestamp the next one must exceed (the stored one of an earlier run).
        require: drop unsigned packets (else they are accepted; a bad signature never is).
    """

    def __init__(self, key: bytes, link_id: int = 0, floor: int = 0, require: bool = False):
        self._stamp = floor + 1  # before the base class sets timestamp = 0
        super().__init__()
        self.secret_key = key
        self.link_id = link_id
        self.sign_outgoing = True
        self.require = require
        self.allow_unsigned_callback = self._allow_unsigned

    @property
    def timestamp(self) -> int:
        now = now_stamp()
        if now > self._stamp:
            self._stamp = now
        return self._stamp

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self._stamp = max(self._stamp, int(value))

    def _allow_unsigned(self, mav, msgid: int) -> bool:
        # pymavlink asks this for unsigned packets and for those whose signature failed:
        # a failed signature is never let through.
        failed = getattr(mav, "signature_failed", False)
        mav.signature_failed = False
        return not self.require and not failed


class SignedParser(mavlink.MAVLink):
    """A pymavlink parser whose signature check compares the signature before it trusts the
    timestamp (see the module's text); `signature_failed` says whether the last signed packet
    it judged failed."""

    signature_failed = False

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        signing = self.signing
        tail = bytes(msgbuf[-13:])
        expected = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        self.signature_failed = True
        if not hmac.compare_digest(expected, tail[7:]):
            return False
        stamp = int.from_bytes(tail[1:7], "little")
        stream = (tail[0], srcSystem, srcComponent)
        last = signing.stream_timestamps.get(stream)
        if last is not None and stamp <= last:
            return False  # a replay, or a stale copy
        if last is None and stamp + NEW_STREAM_SLACK < signing.timestamp:
            return False  # a new stream already a minute old
        signing.stream_timestamps[stream] = stamp
        signing.timestamp = stamp
        self.signature_failed = False
        return True


class LinkSigning:
    """Signing on every endpoint of one link: each endpoint its own link id and `Signing`, all
    sharing one table of stream timestamps; the timestamp kept across runs.

    Args:
        key: the 32-byte key.  require: drop unsigned packets (`Signing`).
        store: where the timestamp outlives the run (default a TimestampStore of the key).
    """

    SAVE_EVERY = 30.0  # wall s between saves of the timestamp while the link is open

    def __init__(self, key: bytes, require: bool = False, store: TimestampStore | None = None):
        self.key, self.require = key, require
        self.store = store if store is not None else TimestampStore(key)
        self.floor = self.store.load()
        self.streams: dict[tuple[int, int, int], int] = {}
        self.signings: list[Signing] = []
        self._saved_at = time.monotonic()

    def signing_for(self, link_id: int) -> Signing:
        """The Signing of the endpoint with link id `link_id` (0..255)."""
        s = Signing(self.key, link_id % 256, self.floor, self.require)
        s.stream_timestamps = self.streams
        self.signings.append(s)
        return s

    def last_stamp(self) -> int:
        """The newest timestamp used or seen on any endpoint (never behind the wall clock)."""
        return max([self.floor] + [s.timestamp for s in self.signings])

    def maybe_save(self) -> None:
        """Keep the timestamp if SAVE_EVERY wall seconds passed since it was last kept."""
        if time.monotonic() - self._saved_at >= self.SAVE_EVERY:
            self.save()

    def save(self) -> bool:
        """Keep the timestamp now (also at close); False if it could not be written."""
        self._saved_at = time.monotonic()
        return self.store.save(self.last_stamp())
