"""`fleet view FILE`: open a Rerun recording (.rrd) in the Rerun viewer.

The viewer is the `rerun` binary that ships with rerun-sdk; this module starts it as a child
process and waits for its window to close, so it never imports rerun itself.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

from fleet.errors import FleetError

RRD_MAGIC = b"RRF2"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `view` subcommand to the CLI."""
    parser = subparsers.add_parser(
        "view", help="open a recording (.rrd) in the Rerun viewer", description=__doc__
    )
    parser.add_argument("file", type=Path, help="a session.rrd written by `fleet run` or replay")
    parser.set_defaults(func=handler)


def check_recording(path: Path) -> None:
    """Raise FleetError unless `path` is a readable Rerun recording file."""
    if not path.is_file():
        raise FleetError(f"{path}: no such recording file")
    try:
        with path.open("rb") as f:
            magic = f.read(len(RRD_MAGIC))
    except OSError as exc:
        raise FleetError(f"{path}: cannot read ({exc.strerror})") from exc
    if magic != RRD_MAGIC:
        raise FleetError(f"{path}: not a Rerun recording (.rrd); expected a session.rrd")


def viewer_binary() -> str | None:
    """Path of the `rerun` viewer binary: next to this Python first, then on PATH."""
    beside = Path(sys.executable).parent / "rerun"
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    return shutil.which("rerun")


def has_display() -> bool:
    """True when a window can be opened (always off Linux; X11 or Wayland on Linux)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def handler(args: argparse.Namespace) -> int:
    """Open `args.file` in the viewer and wait for it; without a display, say how to open it."""
    path: Path = args.file
    check_recording(path)
    binary = viewer_binary()
    if binary is None:
        raise FleetError("the Rerun viewer binary `rerun` is not installed (pip install rerun-sdk)")
    if not has_display():
        print(
            f"no display here: copy {path} to a machine with one and run "
            f"`rerun {path.name}` (or `fleet view {path.name}`); "
            f"`tools/screenshot.py {path}` renders it to PNG headlessly"
        )
        return 0
    return subprocess.call([binary, str(path)])
