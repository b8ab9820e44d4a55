"""`fleet view FILE`: open a Rerun recording (.rrd) in the Rerun viewer.

The viewer is the `rerun` binary that ships with rerun-sdk (`fleet.record.viewer`); this command
starts it as a child process and waits for its window to close, so it never imports rerun.
"""

from __future__ import annotations

import argparse
import subprocess
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `view` subcommand to the CLI."""
    parser = subparsers.add_parser(
        "view", help="open a recording (.rrd) in the Rerun viewer", description=__doc__
    )
    parser.add_argument("file", type=Path, help="a session.rrd written by `fleet run` or replay")
    parser.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    """Open `args.file` in the viewer and wait for it; without a display, say how to open it."""
    from fleet.errors import FleetError
    from fleet.record.viewer import check_recording, has_display, viewer_binary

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
