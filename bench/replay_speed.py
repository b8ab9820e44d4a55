"""Replay throughput: `fleet replay` of a 100k-packet tlog beside pymavlink's bare read of it.

The tlog is synthetic, written with pymavlink's encoders, at the rates the station asks the
vehicles for (fleet.station._stream_rates at 10 control ticks per second): per vehicle
GLOBAL_POSITION_INT and ATTITUDE at 20 Hz, VFR_HUD at 2 Hz, SYS_STATUS and HEARTBEAT at 1 Hz;
the station's heartbeat at 1 Hz and one SET_ATTITUDE_TARGET burst to all vehicles per tick.
Both readers run in this process, alternately, a few times; the table shows medians.
Replay = read + decode + rebuild every tick (+ recompute) + write the .rrd.

Usage: .venv/bin/python bench/replay_speed.py [--packets 100000] [--vehicles 10] [--repeats 3]
Target: replay >= 0.5x the bare read (the recording overhead at most 2x).
"""

from __future__ import annotations

import argparse
import math
import statistics
import struct
import tempfile
import time
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.link.geo import LocalFrame
from fleet.mission.check import load_mission
from fleet.playback.session import replay

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "gaussian-5.toml"


def synthetic_tlog(path: Path, packets: int, vehicles: int) -> int:
    """Write a tlog of about `packets` packets; returns how many were written."""
    mission = load_mission(MISSION)
    lat0, lon0 = mission.vehicles.home[:2]
    frame = LocalFrame(lat0, lon0)
    codecs = {i: mavlink.MAVLink(None, srcSystem=i, srcComponent=1) for i in range(1, vehicles + 1)}
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    speed, stamp, written, tick = 15.0, 1.7e9, 0, 0
    out = bytearray()

    def put(data: bytes) -> None:
        nonlocal written
        out.extend(struct.pack(">Q", int(stamp * 1e6)) + data)
        written += 1

    while written < packets:
        t = tick * 0.05  # one telemetry step; the station ticks every other one
        for i, mav in codecs.items():
            if tick % 20 == 0:
                put(mavlink.MAVLink_heartbeat_message(1, 3, 129 | 1, 15, 4, 3).pack(mav))
                put(mavlink.MAVLink_sys_status_message(0, 0, 0, 500, 12000, 0, 90, 0, 0, 0, 0, 0,
                                                       0).pack(mav))
            heading = 0.3 * i + 0.02 * t
            east = 100.0 * math.cos(i) + speed * t * math.cos(heading)
            north = 100.0 * math.sin(i) + speed * t * math.sin(heading)
            lat, lon = frame.to_geodetic(east, north)
            yaw = math.pi / 2 - heading
            put(mavlink.MAVLink_global_position_int_message(
                int(t * 1000), int(lat * 1e7), int(lon * 1e7), 684000, 100000,
                int(speed * 100 * math.sin(heading)), int(speed * 100 * math.cos(heading)), 0,
                int(math.degrees(yaw) % 360 * 100)).pack(mav))
            put(mavlink.MAVLink_attitude_message(int(t * 1000), 0.1, 0.0, yaw, 0, 0, 0.02
                                                 ).pack(mav))
            if tick % 10 == 0:
                put(mavlink.MAVLink_vfr_hud_message(speed, speed, 0, 50, 100.0, 0).pack(mav))
            stamp += 0.0002
        if tick % 20 == 0:
            put(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(gcs))
        if tick % 2 == 0:
            for i in codecs:
                phi = 0.3 * math.sin(0.1 * t + i)
                q = [math.cos(phi / 2), math.sin(phi / 2), 0.0, 0.0]
                put(mavlink.MAVLink_set_attitude_target_message(
                    int(t * 1000) + 1, i, 1, 198, q, 0, 0, 0, 0).pack(gcs))
        stamp += 0.005
        tick += 1
    path.write_bytes(out)
    return written


def bare_read(path: Path) -> int:
    conn = mavutil.mavlink_connection(str(path))
    n = 0
    while conn.recv_match() is not None:
        n += 1
    conn.close()
    return n


def timed(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    result = fn()
    return time.perf_counter() - t0, result


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--packets", type=int, default=100_000)
    p.add_argument("--vehicles", type=int, default=10)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    mission = load_mission(MISSION)
    with tempfile.TemporaryDirectory() as tmp:
        tlog = Path(tmp) / "synthetic.tlog"
        total = synthetic_tlog(tlog, args.packets, args.vehicles)
        rows: dict[str, list[float]] = {"pymavlink bare read": [], "fleet replay (no mission)": [],
                                        "fleet replay + recompute": []}
        for _ in range(args.repeats):
            dt, n = timed(lambda: bare_read(tlog))
            assert n == total, (n, total)
            rows["pymavlink bare read"].append(dt)
            dt, result = timed(lambda: replay(tlog, Path(tmp) / "a.rrd"))
            summary = result.summary
            assert result.reader.packets == total and summary.ticks > 0
            rows["fleet replay (no mission)"].append(dt)
            dt, _ = timed(lambda: replay(tlog, Path(tmp) / "b.rrd", mission))
            rows["fleet replay + recompute"].append(dt)
    base = statistics.median(rows["pymavlink bare read"])
    print(f"{total} packets, {args.vehicles} vehicles, {summary.ticks} command ticks, "
          f"medians of {args.repeats}")
    print(f"{'reader':28s} {'seconds':>8s} {'packets/s':>10s} {'vs bare':>8s}")
    for name, times in rows.items():
        med = statistics.median(times)
        print(f"{name:28s} {med:8.3f} {total / med:10.0f} {base / med:7.2f}x")


if __name__ == "__main__":
    main()
