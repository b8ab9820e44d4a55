"""The Rerun viewer as a separate process: finding it, whether a window can open, starting it.

No rerun import here: `fleet view` opens a file with the `rerun` binary that ships with
rerun-sdk, and the recorder starts the same binary on its live server.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

from fleet.errors import FleetError

RRD_MAGIC = b"RRF2"


def viewer_binary() -> str | None:
    """Path of the `rerun` viewer binary: next to this Python (a venv) first, then on PATH."""
    beside = Path(sys.executable).parent / "rerun"
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    return shutil.which("rerun")


def has_display() -> bool:
    """True when a window can be opened (always off Linux; X11 or Wayland on Linux)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now (for the recorder's live server)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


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


def spawn_live_viewer(uri: str, saved_to: Path) -> tuple[subprocess.Popen | None, str | None]:
    """Open a viewer on the live server `uri` when there is a display; returns the process and
    a note for the user when none was started (no display, no binary, or it failed), naming
    `saved_to`, where the recording goes either way."""
    binary = viewer_binary()
    if not has_display():
        return None, (f"no display: serving live at {uri} (open it with `rerun {uri}`); "
                      f"the recording is saved to {saved_to} (`fleet view {saved_to}`)")
    if binary is None:
        return None, f"the `rerun` viewer is not installed; recording to {saved_to}"
    try:
        process = subprocess.Popen(
            [binary, uri], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True,  # the viewer outlives the run and its Ctrl-C
        )
    except OSError as exc:
        return None, f"could not start the Rerun viewer ({exc}); see {uri}"
    return process, None
