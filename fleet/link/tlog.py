"""Telemetry log writer in MAVProxy's .tlog format.

Each record is an 8-byte big-endian unsigned count of microseconds since the Unix epoch, then
the raw MAVLink packet exactly as on the wire. pymavlink (`mavutil.mavlink_connection(path)`),
MAVProxy and MAVExplorer read it. The file is flushed at least every `flush_interval` wall
seconds (checked on every write, and by `maybe_flush()` for idle callers), so a crash loses at
most the last second of traffic.
"""

from __future__ import annotations

import math
import struct
import time
from pathlib import Path
from types import TracebackType

_STAMP = struct.Struct(">Q")
_MAX_RECORDS = 4096  # records held before a write, whatever the time


class TlogWriter:
    """Append MAVLink packets to a .tlog file; use as a context manager.

    Args:
        path: file to create (truncated if it exists; parent directories are created).
        flush_interval: wall seconds between flushes to the operating system.

    Attributes:
        packets: packets written so far.
        path: the file.
    """

    def __init__(self, path: str | Path, flush_interval: float = 0.5) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.packets = 0
        self._flush_interval = flush_interval
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed by close()/__exit__
        self._next_flush = time.monotonic() + flush_interval
        # Records wait in a list and go to the file in one write per flush: the link writes
        # every packet it receives or sends, N = 200 vehicles x 80 Hz.
        self._chunks: list[bytes] = []  # whole records (stamp + packet), one or many a chunk
        self._held = 0  # records in _chunks
        self._stamp_of = math.nan  # the last timestamp packed, and its bytes
        self._stamp = b""

    def write(self, packet: bytes, timestamp: float | None = None) -> None:
        """Log one raw packet; `timestamp` is seconds since the epoch (default: now)."""
        if timestamp is None:
            timestamp = time.time()
        if timestamp != self._stamp_of:  # packets read together share their stamp
            self._stamp_of, self._stamp = timestamp, _STAMP.pack(int(timestamp * 1e6))
        self._chunks.append(self._stamp + packet)  # one append: an interrupt never splits one
        self.packets += 1
        self._held += 1
        if self._held >= _MAX_RECORDS:
            self.flush()
        else:
            self.maybe_flush()

    def write_many(self, packets: list[bytes], timestamp: float) -> None:
        """Log raw packets that share one `timestamp` (seconds since the epoch), in order: the
        link's read of a round, one join for all of them."""
        if not packets:
            return
        if timestamp != self._stamp_of:
            self._stamp_of, self._stamp = timestamp, _STAMP.pack(int(timestamp * 1e6))
        stamp = self._stamp
        self._chunks.append(stamp + stamp.join(packets))  # whole records, in one append
        self.packets += len(packets)
        self._held += len(packets)
        if self._held >= _MAX_RECORDS:
            self.flush()
        else:
            self.maybe_flush()

    def maybe_flush(self) -> None:
        """Flush if `flush_interval` has passed since the last flush."""
        if time.monotonic() >= self._next_flush:
            self.flush()

    def flush(self) -> None:
        """Write buffered packets to the file and flush it to the operating system now."""
        chunks, self._chunks = self._chunks, []  # taken first: an interrupt never repeats them
        self._held = 0
        if chunks:
            self._file.write(b"".join(chunks))
        self._file.flush()
        self._next_flush = time.monotonic() + self._flush_interval

    def close(self) -> None:
        """Flush and close the file (idempotent)."""
        if not self._file.closed:
            try:
                self.flush()
            finally:
                self._file.close()

    @property
    def closed(self) -> bool:
        """True once closed."""
        return self._file.closed

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
