"""How the ground station scales: N fake aircraft at a 20 Hz control rate, against bare pymavlink.

For each N the fakes run in one subprocess at --speedup 1 (vehicle i on base port + 10 i) and the
real Station flies a gaussian-field mission in this process over a real Link (with a TlogWriter,
as `fleet run` has; no Rerun recorder unless --recorder) for --seconds of vehicle time. Over the
seeking phase only (after take-off, streams and GUIDED are set up) it reports:

- achieved control rate: ticks per second of vehicle time;
- processing latency, wall_sent - wall_tick: the station's own cost from its telemetry
  snapshot to the last turn command on the wire (p50 and p99 over the ticks);
- telemetry-to-command latency, wall_sent - wall_newest: from the arrival of the newest position
  used to the last command sent; it also holds the wait for the tick (up to one period, 50 ms).
  Arrival is when the link read the packet: it reads a burst up to 2 ms (COALESCE_WALL) after
  the first datagram of it woke it, so a packet may have arrived up to 2 ms earlier;
- station CPU seconds per second of flight (time.process_time, user + system);
- the baseline, measured in the same run on the same traffic while the fakes still fly: bare
  pymavlink parsing every packet the station received during the flight (read back from the
  tlog, one `parse_buffer` call per packet as it arrived in one datagram) and encoding as many
  SET_ATTITUDE_TARGET and HEARTBEAT messages as it sent, in CPU seconds per second of flight,
  and the ratio station / bare.

Each flight flies the link budget --budget (bytes per second per aircraft, both ways; 0: none,
as before budgets) and, past --network-size aircraft, several MAVLink networks (one fakes process
each, fleet.link.network). Also reported: the station's CPU in milliseconds per vehicle-second
(CPU seconds / (N x flight seconds)) and the bytes per second per aircraft each way, from the
link's own counters over the whole flight.

Targets (issue 4): N = 200 at 20 Hz, p99 processing latency < 10 ms, ratio <= 2; (issue 19):
N = 200 on the default budget <= 0.6 ms CPU per vehicle-second and <= 1000 B/s. Figures are
medians over --runs repetitions; the table at the end is markdown for the README. The machine's
load average is printed beside each size: the fakes take about one core of a small machine.
With --pin the fakes get the last CPU and the station the others: on one shared core the fakes,
woken by the station's own commands, can preempt it in the middle of a tick. With --signed the
link is MAVLink 2 signed both ways ([link] require_signed) and the baseline signs what it encodes
and checks the signature of what it parses, with the same key.

    .venv/bin/python bench/station_scale.py [--sizes 200 500 1000] [--seconds 20] [--runs 2]
        [--budget 1000] [--network-size 250] [--pin] [--recorder] [--signed]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import struct
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from fakes_util import free_base_port  # noqa: E402

from fleet.mission.check import parse_mission  # noqa: E402
from fleet.station.session import Flight  # noqa: E402

RATE_HZ = 20.0
TICK = os.sysconf("SC_CLK_TCK")
GCS = 255
SAT, HB = mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET, mavlink.MAVLINK_MSG_ID_HEARTBEAT

MISSION = """
name = "scale-{n}"
[field]
kind = "gaussian"
centre = [3000.0, 2000.0]
std = 1500.0
[swarm]
count = {n}
layout = "random"
radius = {radius}
seed = 1
[control]
rate_hz = {rate}
speed = 15.0
k_gamma = 0.5
[run]
duration = {seconds}
epsilon = 1.0
[vehicles]
speedup = 1.0
base_port = {port}
altitude_step = {step}
network_size = {network_size}
wait = 120.0
[link]
budget = {budget}
"""


class SeekTimer:
    """Reads the CPU and wall clocks of this process and the fakes' CPU when seeking starts and
    ends (the Station's on_phase hook)."""

    def __init__(self) -> None:
        self.fakes_pid: int | None = None
        self.marks: dict[str, tuple[float, float, float]] = {}

    def __call__(self, phase: str) -> None:
        fakes = cpu_seconds(self.fakes_pid) if self.fakes_pid else math.nan
        self.marks[phase] = (time.process_time(), time.time(), fakes)


@dataclass(frozen=True)
class Figures:
    """One flight's figures: rates in Hz, latencies in ms, CPU in seconds per flight second."""

    n: int
    hz: float
    proc_p50: float
    proc_p99: float
    t2c_p50: float
    t2c_p99: float
    cpu: float
    bare: float
    bare_parse: float
    bare_encode: float
    fakes_cpu: float  # the fakes processes, CPU seconds per flight second
    packets_in: float
    load: float
    tick_hz_planned: float  # the control rate the budget carries
    up: float  # bytes per second per aircraft from it (median over aircraft)
    down: float  # ... to it

    @property
    def ms_per_vehicle_second(self) -> float:
        """The station's CPU milliseconds per vehicle-second of flight."""
        return 1e3 * self.cpu / self.n


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of another process and its children (the fakes of each network
    are children of the first), from /proc."""
    total = 0.0
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(stat.parent.name) == pid or int(fields[1]) == pid:
            total += (int(fields[11]) + int(fields[12])) / TICK
    return total


def tlog_packets(path: Path) -> list[tuple[float, int, int, bytes]]:
    """(epoch seconds, sysid, msgid, packet) of every record in a tlog."""
    data = path.read_bytes()
    out = []
    i = 0
    while i + 9 <= len(data):
        stamp = struct.unpack_from(">Q", data, i)[0] * 1e-6
        j = i + 8
        magic = data[j]
        if magic == 0xFD:
            size = 12 + data[j + 1] + (13 if data[j + 2] & 1 else 0)
            sysid, msgid = data[j + 5], int.from_bytes(data[j + 7 : j + 10], "little")
        elif magic == 0xFE:
            size = 8 + data[j + 1]
            sysid, msgid = data[j + 3], data[j + 5]
        else:
            raise ValueError(f"{path}: no MAVLink packet at byte {j}")
        out.append((stamp, sysid, msgid, data[j : j + size]))
        i = j + size
    return out


def bare_pymavlink(received: list[bytes], attitude_targets: int, heartbeats: int,
                   key: bytes | None = None) -> tuple[float, float]:
    """CPU seconds bare pymavlink takes to parse `received` (one packet per call, as datagrams
    arrive) and to encode that many SET_ATTITUDE_TARGET and HEARTBEAT messages (with `key`,
    checking and making signatures)."""
    parser = mavlink.MAVLink(None, srcSystem=GCS, srcComponent=190)
    packer = mavlink.MAVLink(None, srcSystem=GCS, srcComponent=190)
    if key is not None:
        parser.signing.secret_key = packer.signing.secret_key = key
        packer.signing.sign_outgoing, packer.signing.timestamp = True, 1
        parser.signing.allow_unsigned_callback = lambda *_: False
    t0 = time.process_time()
    for packet in received:
        parser.parse_buffer(packet)
    parse = time.process_time() - t0
    q = [0.99, 0.1, 0.0, 0.0]
    t0 = time.process_time()
    for k in range(attitude_targets):
        mavlink.MAVLink_set_attitude_target_message(
            k, k % 200 + 1, 1, 198, q, 0.0, 0.0, 0.0, 0.0
        ).pack(packer)
    for _ in range(heartbeats):
        mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(packer)
    return parse, time.process_time() - t0


def pin(fakes_pid: int) -> set[int]:
    """Put the fakes on the last CPU and this process on the others; return our old CPU set."""
    mine = os.sched_getaffinity(0)
    cpus = sorted(mine)
    if len(cpus) > 1:
        os.sched_setaffinity(fakes_pid, {cpus[-1]})
        os.sched_setaffinity(0, set(cpus[:-1]))
    return mine


def fly(n: int, seconds: float, recorder: bool, pinned: bool = False, signed: bool = False,
        budget: float = 1000.0, network_size: int = 250, rate: float = RATE_HZ) -> Figures:
    """Fly one mission with n fakes for `seconds` of vehicle time; measure it. `pinned` keeps
    the fakes and the station on different CPUs (see --pin); `signed` signs the link; `budget`
    B/s per aircraft (0: none); `network_size` aircraft a MAVLink network; `rate` control
    ticks a second."""
    base = free_base_port(n)
    key = os.urandom(32) if signed else None
    with tempfile.TemporaryDirectory(prefix="station-scale-") as tmp:
        text = MISSION.format(n=n, seconds=seconds, rate=rate, port=base,
                              radius=max(50.0, 10.0 * math.sqrt(n)), budget=budget,
                              network_size=network_size, step=min(2.0, 400.0 / n))
        if key is not None:
            (Path(tmp) / "key").write_text(key.hex())
            os.environ["XDG_STATE_HOME"] = str(Path(tmp) / "state")
            text += f'[link]\nsigning_key_file = "{Path(tmp) / "key"}"\nrequire_signed = true\n'
        return _fly(parse_mission(text), Path(tmp), n, recorder, pinned, key)


def _fly(mission, tmp: Path, n: int, recorder: bool, pinned: bool, key: bytes | None
         ) -> Figures:
    timer = SeekTimer()
    with Flight(mission, tmp, record=recorder, on_phase=timer) as flight:
        timer.fakes_pid = flight.fakes.process.pid
        cpus = pin(timer.fakes_pid) if pinned else None
        try:
            flight.fly()
        finally:
            if cpus is not None:
                os.sched_setaffinity(0, cpus)
        if flight.recorder is not None:
            flight.recorder.close()
        # The baseline runs while the fakes still fly and stream, so it shares the station's
        # conditions (the other core busy with the fakes).
        for log in flight.tlogs.values():
            log.flush()
        (cpu0, epoch0, fakes0), (cpu1, epoch1, fakes1) = timer.marks["seeking"], \
            timer.marks["ending"]
        window = [p for log in flight.tlogs.values() for p in tlog_packets(log.path)
                  if epoch0 <= p[0] <= epoch1]
        received = [p[3] for p in window if p[1] != GCS]
        sent_sat = sum(1 for p in window if p[1] == GCS and p[2] == SAT)
        sent_hb = sum(1 for p in window if p[1] == GCS and p[2] == HB)
        if cpus is not None:  # the baseline on the station's CPU, as the station ran
            pin(timer.fakes_pid)
        try:
            parse, encode = bare_pymavlink(received, sent_sat, sent_hb, key)
        finally:
            if cpus is not None:
                os.sched_setaffinity(0, cpus)
        station = flight.station
        link = station.link_use()
    stats = station.tick_stats
    span_wall = epoch1 - epoch0
    proc = np.array([s.wall_sent - s.wall_tick for s in stats]) * 1e3
    t2c = np.array([s.wall_sent - s.wall_newest for s in stats]) * 1e3
    span = stats[-1].t - stats[0].t
    cpu = (cpu1 - cpu0) / span_wall
    bare = (parse + encode) / span_wall
    return Figures(
        n=n, hz=(len(stats) - 1) / span if span > 0 else math.nan,
        proc_p50=float(np.percentile(proc, 50)), proc_p99=float(np.percentile(proc, 99)),
        t2c_p50=float(np.nanpercentile(t2c, 50)), t2c_p99=float(np.nanpercentile(t2c, 99)),
        cpu=cpu, bare=bare, bare_parse=parse / span_wall, bare_encode=encode / span_wall,
        fakes_cpu=(fakes1 - fakes0) / span_wall,
        packets_in=len(received) / span_wall, load=os.getloadavg()[0],
        tick_hz_planned=link["tick_hz"], up=link["median"].get("up", math.nan),
        down=link["median"].get("down", math.nan),
    )


def median(flights: list[Figures]) -> Figures:
    """Field-wise median of repeated flights of one size."""
    values = {k: statistics.median(getattr(f, k) for f in flights)
              for k in Figures.__dataclass_fields__}
    values["n"] = flights[0].n
    return Figures(**values)


def table(rows: list[Figures], spreads: list[tuple[float, float]], seconds: float, runs: int,
          recorder: bool, pinned: bool, budget: float, rate: float = RATE_HZ) -> str:
    head = ("| N | budget B/s | control Hz | processing p50 / p99 ms | telemetry-to-command "
            "p50 / p99 ms | packets in /s | B/s up / down per aircraft | station CPU s/s "
            "| ms CPU per vehicle-s | bare pymavlink CPU s/s | ratio | ratio min-max "
            "| load (1 min) |")
    lines = [head, "|" + "---|" * 13]
    for r, (lo, hi) in zip(rows, spreads, strict=True):
        lines.append(
            f"| {r.n} | {budget:g} | {r.hz:.1f} | {r.proc_p50:.2f} / {r.proc_p99:.2f} | "
            f"{r.t2c_p50:.1f} / {r.t2c_p99:.1f} | {r.packets_in:.0f} | {r.up:.0f} / "
            f"{r.down:.0f} | {r.cpu:.3f} | {r.ms_per_vehicle_second:.3f} | "
            f"{r.bare:.3f} | {r.cpu / r.bare:.2f} | {lo:.2f}-{hi:.2f} | {r.load:.2f} |"
        )
    note = (f"\nMedians of {runs} flight(s) of {seconds:g} s vehicle time per size, fakes at "
            f"speed-up 1 in one process per network, control at {rate:g} Hz (on predicted "
            f"states; the budget paces the turn commands), tlog on, Rerun "
            f"recorder {'on' if recorder else 'off'}; {os.cpu_count()} CPUs"
            f"{', fakes and station pinned to different CPUs' if pinned else ''}. Bare pymavlink = "
            "parse every received packet + encode the SET_ATTITUDE_TARGET and HEARTBEAT "
            "messages sent (no sockets). Targets (N = 200): 20 Hz, processing p99 < 10 ms, "
            "ratio <= 2.")
    return "\n".join(lines) + note


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[200, 500, 1000])
    ap.add_argument("--budget", type=float, default=1000.0,
                    help="bytes per second per aircraft, both ways (0: no budget)")
    ap.add_argument("--network-size", type=int, default=250,
                    help="aircraft a MAVLink network (one fakes process each)")
    ap.add_argument("--seconds", type=float, default=20.0, help="flight, s of vehicle time")
    ap.add_argument("--rate", type=float, default=RATE_HZ,
                    help="control ticks a second (the default mission asks 10)")
    ap.add_argument("--runs", type=int, default=2, help="repetitions per size")
    ap.add_argument("--recorder", action="store_true", help="also log to a Rerun recording")
    ap.add_argument("--signed", action="store_true",
                    help="sign the link both ways (and the baseline's packets)")
    ap.add_argument("--pin", action="store_true",
                    help="fakes on the last CPU, the station on the others (no wake-ups of "
                         "the fakes preempting a tick)")
    args = ap.parse_args(argv)
    rows, spreads = [], []
    for n in args.sizes:
        flights = []
        for k in range(args.runs):
            f = fly(n, args.seconds, args.recorder, args.pin, args.signed, args.budget,
                    args.network_size, args.rate)
            flights.append(f)
            print(f"N={n} run {k + 1}: {f.hz:.1f} Hz, processing p50/p99 {f.proc_p50:.2f}/"
                  f"{f.proc_p99:.2f} ms, telemetry-to-command {f.t2c_p50:.1f}/{f.t2c_p99:.1f} ms, "
                  f"{f.packets_in:.0f} packets/s, CPU {f.cpu:.3f} s/s vs bare {f.bare:.3f} "
                  f"(parse {f.bare_parse:.3f} + encode {f.bare_encode:.3f}) = "
                  f"{f.cpu / f.bare:.2f}x, {f.ms_per_vehicle_second:.3f} ms CPU per vehicle-s, "
                  f"{f.up:.0f}/{f.down:.0f} B/s up/down, fakes {f.fakes_cpu:.2f} CPU s/s, load "
                  f"{f.load:.2f}",
                  flush=True)
        rows.append(median(flights))
        ratios = [f.cpu / f.bare for f in flights]
        spreads.append((min(ratios), max(ratios)))
    print()
    print(table(rows, spreads, args.seconds, args.runs, args.recorder, args.pin, args.budget,
                args.rate))
    return 0


if __name__ == "__main__":
    sys.exit(main())
