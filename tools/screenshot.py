"""Render a fleet recording (.rrd) to a PNG with a headless Rerun viewer.

    .venv/bin/python tools/screenshot.py runs/<run>/session.rrd docs/recording-example.png

The viewer binary ships with rerun-sdk. Without a GPU it renders with Mesa's software Vulkan
driver (lavapipe): on Debian/Ubuntu `apt-get install -y mesa-vulkan-drivers libvulkan1`.
The time cursor is put at the end of the recording (or at --time seconds) on vehicle time.
"""

from __future__ import annotations

import argparse
import os
import socket
import sys
import tempfile
import time
from pathlib import Path

from rerun.experimental import ViewerClient

from fleet.record.rrd import RrdRecording

NOTIFICATION_SECONDS = 6.0  # the viewer's start-up toasts fade after a few seconds


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def screenshot(
    rrd: Path,
    png: Path,
    *,
    timeline: str = "vehicle_time",
    at: float | None = None,
    settle: float = NOTIFICATION_SECONDS,
) -> None:
    """Open `rrd` in a headless viewer (1920x1080) and save what it shows to `png`.

    Args:
        rrd: the recording.
        png: output file (its folder is created).
        timeline: timeline to put the cursor on.
        at: seconds on `timeline` to show; None = the last logged frame.
        settle: wall seconds to wait for the viewer to load and its notifications to fade.
    """
    rrd, png = rrd.resolve(), png.resolve()
    if at is None:
        times, _ = RrdRecording(rrd).points(timeline=timeline)
        at = float(times[-1]) if len(times) else 0.0
    png.parent.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("XDG_RUNTIME_DIR", tempfile.mkdtemp(prefix="fleet-xdg-"))
    os.environ.setdefault("RUST_LOG", "error")  # keeps info/warn toasts off the picture
    binary = Path(sys.executable).parent / "rerun"
    viewer = ViewerClient.spawn(
        headless=True,
        port=_free_port(),
        hide_welcome_screen=True,
        executable_path=str(binary) if binary.is_file() else None,
    )
    try:
        viewer.open(str(rrd))
        viewer.set_time(timeline, duration=at, play_state="paused")
        time.sleep(settle)
        viewer.save_screenshot(str(png))
    finally:
        viewer.quit()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rrd", type=Path, help="recording to render")
    parser.add_argument("png", type=Path, help="PNG file to write")
    parser.add_argument("--timeline", default="vehicle_time", help="timeline of the cursor")
    parser.add_argument("--time", type=float, default=None, help="seconds; default: the end")
    parser.add_argument(
        "--settle",
        type=float,
        default=NOTIFICATION_SECONDS,
        help="seconds to wait before the screenshot",
    )
    args = parser.parse_args(argv)
    try:
        screenshot(args.rrd, args.png, timeline=args.timeline, at=args.time, settle=args.settle)
    except RuntimeError as exc:
        print(
            f"screenshot: {exc}\n(no GPU? install Mesa's software Vulkan driver: "
            "apt-get install -y mesa-vulkan-drivers libvulkan1)",
            file=sys.stderr,
        )
        return 1
    print(args.png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
