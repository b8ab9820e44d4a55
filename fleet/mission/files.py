"""The files a user names, read with bounds: a regular file under a size cap, parsed without
recursing past Python's limit, and names made safe to use as file names.

A named pipe, a device or a folder given as a mission, sweep, grid or run.json would block the
read or never end; a file of many megabytes takes a minute to parse; 30 000 nested arrays
overflow the parser's stack. Each is refused at once with one line naming the file and why.
The file is opened without blocking and checked on its open descriptor, so what is checked is
what is read.
"""

from __future__ import annotations

import json
import os
import stat
import tomllib
from pathlib import Path
from typing import Any, BinaryIO

from fleet.errors import FleetError

MiB = 2**20
# The largest file of each kind: far above any real one (a 254-vehicle mission with explicit
# positions is about 10 kB; run.json keeps the mission and the summary; a grid of 4000 x 4000
# float64 samples is 128 MiB), far below what takes minutes to read.
LIMITS = {"mission file": 1 * MiB, "sweep file": 1 * MiB, "run manifest": 16 * MiB,
          "grid file (.npy)": 256 * MiB, "grid file (.csv)": 32 * MiB,
          "initial-swarms file": 256 * MiB, "cached cell": 64 * MiB}

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a named pipe"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def open_bounded(path: Path, what: str, error: type[FleetError] = FleetError) -> BinaryIO:
    """`path` opened for binary reading if it is a regular file no larger than LIMITS[what];
    else `error` naming the file and why (absent, not a regular file, too large, unreadable)."""
    limit = LIMITS[what]
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the name
        raise error(f"{path}: cannot read {what}: {_reason(exc)}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = next((name for test, name in _KINDS if test(info.st_mode)), "not a file")
            raise error(f"{path}: not a regular file ({kind}); a {what} must be one")
        if info.st_size > limit:
            raise error(f"{path}: larger than the {limit // MiB} MiB a {what} may be "
                        f"({info.st_size / MiB:.1f} MiB)")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_text(path: Path, what: str, error: type[FleetError] = FleetError) -> str:
    """The UTF-8 text of `path`, read as open_bounded allows; `error` naming it otherwise."""
    limit = LIMITS[what]
    with open_bounded(path, what, error) as fh:
        try:
            data = fh.read(limit + 1)
        except OSError as exc:
            raise error(f"{path}: cannot read {what}: {_reason(exc)}") from None
    if len(data) > limit:  # it grew after it was checked
        raise error(f"{path}: larger than the {limit // MiB} MiB a {what} may be")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: cannot read {what}: not UTF-8 text (byte {exc.start})") from None


# tomllib takes time quadratic in the parts of a dotted key (30 000 parts: 90 s); a real key
# has two or three
MAX_KEY_DOTS = 100


def parse_toml(text: str, where: str, error: type[FleetError] = FleetError) -> dict[str, Any]:
    """TOML `text` as a dict; `error` starting with `where` when it is not TOML, nests deeper
    than the parser can follow or has a dotted key of more than MAX_KEY_DOTS parts."""
    for number, line in enumerate(text.splitlines(), 1):
        if line.rpartition("=")[0].count(".") > MAX_KEY_DOTS:
            raise error(f"{where}not valid TOML: line {number}: a dotted key of more than "
                        f"{MAX_KEY_DOTS} parts")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{where}not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{where}not valid TOML: arrays or tables nested too deeply") from None


def parse_json(text: str, where: str, error: type[FleetError] = FleetError) -> Any:
    """JSON `text`; `error` starting with `where` when it is not JSON or nests too deeply."""
    try:
        return json.loads(text)
    except ValueError as exc:
        raise error(f"{where}not valid JSON: {exc}") from None
    except RecursionError:
        raise error(f"{where}not valid JSON: arrays or objects nested too deeply") from None


SAFE = frozenset("-_.+ ")
NAME_LENGTH = 64


def safe_name(name: str, fallback: str) -> str:
    """`name` as a file name anywhere: letters, digits and -_.+ and space kept, every other
    character (slashes, NUL, controls, colons) an underscore, no leading dot or space, at most
    NAME_LENGTH characters; `fallback` when nothing is left."""
    kept = "".join(c if (c.isalnum() and c.isprintable()) or c in SAFE else "_" for c in name)
    kept = kept.lstrip(". ")[:NAME_LENGTH].rstrip(". ")
    return kept or fallback


def shown(value: Any) -> str:
    """A value as an error message quotes it: true/false as TOML and JSON spell them, the
    rest as Python's repr (strings quoted), cut short past 60 characters."""
    text = ("true" if value else "false") if isinstance(value, bool) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _reason(exc: Exception) -> str:
    return getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
