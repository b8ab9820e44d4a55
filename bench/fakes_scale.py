"""How many fake aircraft one `python -m fakes` process simulates in real time.

For each N the fakes run at --speedup 1 with 100 Hz physics, every vehicle asked (with
MAV_CMD_SET_MESSAGE_INTERVAL, as a station does) for GLOBAL_POSITION_INT and ATTITUDE at 20 Hz
each, on top of the 1 Hz defaults, all sent to this process (--gcs). Over a window we measure the
simulation clock against the wall clock (time_boot_ms of vehicle 1), the packets received, and
the server's CPU share from /proc. Real time means sim/wall >= 0.98 and >= 95 % of the requested
packets arrive. N stops at 254: MAVLink system ids are 1..255 and 255 is the station's, so
the projected compute limit N / cpu share is printed too. Baseline, measured in the same run:
the CPU share that bare pymavlink encoding of the same 40 N messages per second costs (encode
and pack only: no physics, no scheduling, no sockets).

    .venv/bin/python bench/fakes_scale.py [--sizes 50,100,150,200,254] [--runs 3] [--window 4]
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import struct
import subprocess
import sys
import time
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fakes.ports import free_base_port

ROOT = Path(__file__).resolve().parents[1]
GPI, ATT = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_ATTITUDE
HZ = 20.0
TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def baseline_share(n: int, seconds: float = 0.5) -> float:
    """CPU seconds per second of bare pymavlink encoding of 20 Hz GPI + ATTITUDE for n vehicles."""
    mavs = [mavlink.MAVLink(None, srcSystem=i + 1, srcComponent=1) for i in range(n)]
    count = int(2 * HZ * n * seconds)
    t0 = time.process_time()
    for k in range(count // 2):
        mav = mavs[k % n]
        mav.global_position_int_encode(k, -353632610 + k, 1491652300, 684000, 100000,
                                       1200, 800, 0, 3300).pack(mav)
        mav.attitude_encode(k, 0.3, 0.0, 1.2, 0.01, 0.02, 0.2).pack(mav)
    return (time.process_time() - t0) / seconds


def measure(n: int, window: float) -> dict:
    base = free_base_port(n + 1)
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 24)
    gcs.bind(("127.0.0.1", base + 10 * n))
    cmd = [sys.executable, "-m", "fakes", "--vehicles", str(n), "--base-port", str(base),
           "--gcs", f"127.0.0.1:{base + 10 * n}", "--speedup", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                            cwd=ROOT, text=True)
    try:
        assert proc.stdout.readline().startswith("fakes: ready")
        station = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        for i in range(n):
            for msgid in (GPI, ATT):
                msg = station.command_long_encode(i + 1, 1, 511, 0, msgid, 1e6 / HZ, 0, 0, 0, 0, 0)
                gcs.sendto(msg.pack(station), ("127.0.0.1", base + 10 * i))
                station.seq = (station.seq + 1) & 0xFF
        gcs.settimeout(0.2)
        _drain(gcs, time.monotonic() + 1.5)
        counts = {GPI: 0, ATT: 0}
        first = last = None
        cpu0, wall0 = cpu_seconds(proc.pid), time.monotonic()
        end = wall0 + window
        while time.monotonic() < end:
            try:
                data = gcs.recv(512)
            except TimeoutError:
                continue
            if len(data) < 14 or data[0] != 253:
                continue
            msgid = data[7] | data[8] << 8 | data[9] << 16
            if msgid in counts:
                counts[msgid] += 1
                if msgid == GPI and data[5] == 1:
                    t = struct.unpack_from("<I", data, 10)[0] / 1000.0
                    stamp = (time.monotonic(), t)
                    first = first or stamp
                    last = stamp
        cpu = cpu_seconds(proc.pid) - cpu0
        wall = time.monotonic() - wall0
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        gcs.close()
    sim_ratio = (last[1] - first[1]) / (last[0] - first[0]) if first and last != first else 0.0
    delivered = (counts[GPI] + counts[ATT]) / (2 * HZ * n * wall)
    return {"sim_ratio": sim_ratio, "delivered": delivered, "cpu": cpu / wall}


def _drain(sock: socket.socket, until: float) -> None:
    while time.monotonic() < until:
        try:
            sock.recv(512)
        except TimeoutError:
            continue


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="50,100,150,200,254")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--window", type=float, default=4.0, help="wall seconds measured per run")
    args = ap.parse_args(argv)
    print(f"fakes scale: 100 Hz physics, GLOBAL_POSITION_INT + ATTITUDE at {HZ:g} Hz each, "
          f"median of {args.runs} runs, {args.window:g} s windows, {os.cpu_count()} CPUs")
    print(f"{'N':>5} {'sim/wall':>9} {'delivered':>10} {'cpu share':>10} "
          f"{'encode-only':>12} {'x baseline':>11}  real time")
    largest = None
    for n in (int(s) for s in args.sizes.split(",")):
        runs = [measure(n, args.window) for _ in range(args.runs)]
        med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        base = statistics.median(baseline_share(n) for _ in range(args.runs))
        ok = med["sim_ratio"] >= 0.98 and med["delivered"] >= 0.95
        print(f"{n:5d} {med['sim_ratio']:9.3f} {med['delivered']:9.1%} {med['cpu']:9.1%} "
              f"{base:11.1%} {med['cpu'] / base:10.1f}x  {'yes' if ok else 'NO'}", flush=True)
        if not ok:
            break
        largest = n
    print(f"largest N in real time: {largest}"
          + (f" (cpu share {med['cpu']:.0%}; compute-bound projection ~{largest / med['cpu']:.0f})"
             if largest and med["cpu"] > 0 else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
