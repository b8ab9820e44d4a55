"""Reading a telemetry log (.tlog) robustly: records framed here, packets decoded by pymavlink.

A tlog is a sequence of records: an 8-byte big-endian count of microseconds since the epoch,
then one raw MAVLink packet (MAVProxy's format, written by `fleet.tlog`, MAVProxy and QGC).
`TlogReader` frames the records itself and decodes each packet with pymavlink's codec, so a
record cut short or damaged costs only that record: it resynchronises on the next plausible
timestamp followed by a MAVLink magic byte and a packet whose CRC checks, and counts the bytes it
skipped and where.
"""

from __future__ import annotations

import heapq
import mmap
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.errors import FleetError

HEAD_LIMIT = 65536  # bytes: a file with no packet this far in is not a tlog
MAX_JUMP = 3 * 24 * 3600 * 1e6  # µs a resynchronised timestamp may differ from the last good one
_STAMP = struct.Struct(">Q")


class TlogError(FleetError):
    """A file that is not a telemetry log at all."""


@dataclass
class Gap:
    """Bytes skipped while reading: `offset` in the file, `length` bytes, `reason`."""

    offset: int
    length: int
    reason: str


class TlogReader:
    """Iterate over (timestamp s since the epoch, pymavlink message) of a tlog, in file order.

    Args:
        path: the .tlog file.

    Attributes (final once iteration ends):
        packets: good packets yielded.  unknown: packets of message ids this dialect lacks
            (framed by their length, not yielded).  bad_packets: records that failed to decode.
        skipped_bytes: bytes not part of any good or unknown packet.  gaps: where they were.
        size: the file size in bytes.

    Raises (on iteration):
        TlogError: no valid packet within the first 64 KiB (or the file is empty).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise TlogError(f"{self.path}: no such telemetry log")
        self.size = self.path.stat().st_size
        self.packets = 0
        self.unknown = 0
        self.bad_packets = 0
        self.skipped_bytes = 0
        self.gaps: list[Gap] = []
        self._mav = mavlink.MAVLink(None)
        self._mav.robust_parsing = True

    def _frame(self, data, pos: int, n: int, last: int | None, resync: bool):
        """Decode the record at pos: (timestamp µs, message or None if unknown, end) or None."""
        if pos + 16 > n:
            return None
        magic = data[pos + 8]
        if magic == 0xFD:
            end = pos + 20 + data[pos + 9] + (13 if data[pos + 10] & 1 else 0)
        elif magic == 0xFE:
            end = pos + 16 + data[pos + 9]
        else:
            return None
        if end > n:
            return None
        (stamp,) = _STAMP.unpack_from(data, pos)
        if last is not None and abs(stamp - last) > MAX_JUMP:
            return None
        try:
            msg = self._mav.decode(bytearray(data[pos + 8 : end]))
        except (mavlink.MAVError, struct.error, TypeError, ValueError, IndexError):
            return None
        if isinstance(msg, mavlink.MAVLink_unknown):
            # No CRC extra to check it by: believe its framing only if a record follows.
            if resync or not self._record_at(data, end, n, stamp):
                return None
            return stamp, None, end
        return stamp, msg, end

    @staticmethod
    def _record_at(data, pos: int, n: int, last: int) -> bool:
        """True at the end of the file or where a plausible record header starts."""
        if pos == n:
            return True
        if pos + 9 > n or data[pos + 8] not in (0xFD, 0xFE):
            return False
        return abs(_STAMP.unpack_from(data, pos)[0] - last) <= MAX_JUMP

    def _resync(self, data, pos: int, n: int, last: int | None):
        """The first good record after pos (its start and decoded frame), or (n, None)."""
        start = pos + 9
        while True:
            hits = [i for i in (data.find(b"\xfd", start), data.find(b"\xfe", start)) if i >= 0]
            if not hits:
                return n, None
            j = min(hits)
            found = self._frame(data, j - 8, n, last, resync=True)
            if found is not None:
                return j - 8, found
            if last is None and j > HEAD_LIMIT:
                return n, None
            start = j + 1

    def check(self) -> None:
        """Raise TlogError unless the file starts like a tlog (reads at most its head)."""
        probe = TlogReader(self.path)
        for _ in probe:
            break

    def __iter__(self) -> Iterator[tuple[float, mavlink.MAVLink_message]]:
        if self.size == 0:
            raise TlogError(f"{self.path}: empty file, not a telemetry log")
        with open(self.path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
            yield from self._records(data, len(data))

    def _records(self, data, n: int):
        pos, last = 0, None
        while pos < n:
            found = self._frame(data, pos, n, last, resync=False)
            if found is None:
                if last is None and self.packets == 0 and n - pos < 16:
                    raise TlogError(f"{self.path}: not a telemetry log ({n} bytes, too short "
                                    "for one timestamped MAVLink packet)")
                if n - pos < 16 or self._cut(data, pos, n):
                    self._skip(pos, n - pos, "truncated record at the end of the file")
                    return
                self.bad_packets += 1
                nxt, found = self._resync(data, pos, n, last)
                if found is None and last is None:
                    raise TlogError(f"{self.path}: not a telemetry log (no timestamped MAVLink "
                                    f"packet in its first {min(n, HEAD_LIMIT)} bytes)")
                self._skip(pos, nxt - pos, "bad record" if found else "no packet after this")
                if found is None:
                    return
                pos = nxt
            stamp, msg, end = found
            pos = end
            if msg is None:
                self.unknown += 1
                continue
            last = stamp
            self.packets += 1
            ts = stamp * 1e-6
            msg._timestamp = ts
            yield ts, msg

    def _cut(self, data, pos: int, n: int) -> bool:
        """True when the record at pos is a plausible packet start that runs past the end."""
        magic = data[pos + 8] if pos + 8 < n else None
        if magic == 0xFD and pos + 10 < n:
            return pos + 20 + data[pos + 9] + (13 if data[pos + 10] & 1 else 0) > n
        if magic == 0xFE and pos + 9 < n:
            return pos + 16 + data[pos + 9] > n
        return magic is None

    def _skip(self, offset: int, length: int, reason: str) -> None:
        if length > 0:
            self.skipped_bytes += length
            self.gaps.append(Gap(offset, length, reason))


class MergedReader:
    """Several networks' tlogs read as one log: (timestamp s, message, id offset) in timestamp
    order, each message with its network's id offset (fleet.link.network).

    Args:
        sources: (tlog path, id offset) of each network.

    Attributes (final once iteration ends): readers: the TlogReader of each tlog; packets,
    unknown, bad_packets, skipped_bytes: their sums; gaps: every reader's, each with its file.
    """

    def __init__(self, sources: list[tuple[Path, int]]) -> None:
        self.readers = [TlogReader(path) for path, _ in sources]
        self.offsets = [offset for _, offset in sources]

    def check(self) -> None:
        """Raise TlogError unless every file starts like a tlog."""
        for reader in self.readers:
            reader.check()

    def __iter__(self) -> Iterator[tuple[float, mavlink.MAVLink_message, int]]:
        streams = [_tagged(reader, k, offset)
                   for k, (reader, offset) in enumerate(zip(self.readers, self.offsets,
                                                            strict=True))]
        # Ties keep file order within a log; the key never compares two messages.
        for ts, _, msg, offset in heapq.merge(*streams, key=lambda r: (r[0], r[1])):
            yield ts, msg, offset

    def _sum(self, name: str) -> int:
        return sum(getattr(r, name) for r in self.readers)

    @property
    def packets(self) -> int:
        return self._sum("packets")

    @property
    def unknown(self) -> int:
        return self._sum("unknown")

    @property
    def bad_packets(self) -> int:
        return self._sum("bad_packets")

    @property
    def skipped_bytes(self) -> int:
        return self._sum("skipped_bytes")

    @property
    def gaps(self) -> list[Gap]:
        if len(self.readers) == 1:
            return self.readers[0].gaps
        return [Gap(g.offset, g.length, f"{r.path.name}: {g.reason}")
                for r in self.readers for g in r.gaps]


def _tagged(reader: TlogReader, k: int, offset: int):
    """(timestamp, k, message, offset) of each record of `reader`, the k-th log."""
    for ts, msg in reader:
        yield ts, k, msg, offset
