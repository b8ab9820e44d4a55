"""`fleet replay FILE.tlog`: rebuild a Rerun recording from a telemetry log, on its own clock.

Decodes the vehicles (by system id), their positions, headings, modes, arming, link gaps and
field readings, and the turn commands the station sent; with the mission (run.json beside the
tlog, or --mission) it re-runs the controller on the recorded telemetry and logs "recorded" vs
"recomputed" commands (--k-gamma / --profile for what-if). --to udp:HOST:PORT re-streams the
vehicles' packets as live MAVLink instead (like mavplayback), paced by --speed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="replay a telemetry log (.tlog) into a Rerun recording",
                       description=__doc__.splitlines()[0])
    p.add_argument("tlog", type=Path, nargs="+",
                   help="a session.tlog (or any MAVProxy/QGC .tlog), a run folder (every "
                   "network's tlog), or several networks' tlogs, replayed as one swarm")
    p.add_argument("--speed", type=float, default=None,
                   help="tlog seconds per wall second (0 = as fast as possible; default 0, "
                        "or 1 with --to)")
    p.add_argument("--viewer", action="store_true", help="show the replay live in Rerun")
    p.add_argument("--out", type=Path, default=None,
                   help="the .rrd to write (default: <tlog>.replay.rrd beside the tlog)")
    p.add_argument("--mission", type=Path, default=None,
                   help="mission file to recompute with (default: run.json beside the tlog)")
    p.add_argument("--k-gamma", type=float, default=None, help="what-if gain for recompute, 1/s")
    p.add_argument("--profile", choices=("ardupilot", "rate"), default=None,
                   help="what-if turn profile for recompute")
    p.add_argument("--to", default=None, metavar="udp:HOST:PORT",
                   help="re-stream the vehicles' packets as live MAVLink to this address")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from fleet.errors import FleetError
    from fleet.playback.session import recorded_mission, replay
    from fleet.playback.stream import parse_address
    from fleet.records import vehicle_list

    # The API's replay without --to; re-streaming stays the command's own (fleet.playback.stream).

    if args.speed is not None and args.speed < 0:
        raise FleetError(f"--speed {args.speed:g}: expected 0 (as fast as possible) or more")
    if args.k_gamma is not None and not args.k_gamma > 0:
        raise FleetError(f"--k-gamma {args.k_gamma:g}: expected a positive gain (1/s)")
    to = parse_address(args.to) if args.to else None
    speed = args.speed if args.speed is not None else (1.0 if to else 0.0)
    first = args.tlog[0]
    mission = recorded_mission(first, args.mission)
    if mission is None and (args.k_gamma is not None or args.profile is not None):
        raise FleetError("--k-gamma/--profile need the mission: no run.json beside "
                         f"{first}; pass --mission FILE")
    out = args.out if args.out is not None else (
        first / "session.replay.rrd" if first.is_dir() else first.with_suffix(".replay.rrd"))
    if not out.parent.is_dir():
        raise FleetError(f"--out {out}: folder {out.parent} does not exist")
    result = replay(list(args.tlog), out, mission, args.k_gamma, args.profile, speed,
                    args.viewer, to)
    summary, reader = result.summary, result.reader
    vehicles = vehicle_list(summary.vehicles) or "none"
    names = " ".join(str(p) for p in args.tlog)
    text = (f"{names}: {reader.packets} packets, {len(summary.vehicles)} vehicles "
            f"({vehicles}), {summary.duration:.1f} s of vehicle time ({summary.wall_span:.1f} s "
            f"recorded), {summary.ticks} command ticks, {reader.skipped_bytes} bytes skipped")
    if mission is not None:
        text += f"; recomputed with mission {mission.name}"
    if result.streamed is not None:
        text += f"; {result.streamed} packets streamed to {args.to}"
    print(text + f"; recording: {out}")
    if summary.strays:
        print("fleet replay: packets from refused or unknown systems dropped: " + ", ".join(
            f"{i} x{n}" for i, n in summary.strays.items()), file=sys.stderr)
    if summary.bad_readings:
        print("fleet replay: bad readings dropped (as the station dropped them): " + ", ".join(
            f"v{i} x{n}" for i, n in summary.bad_readings.items()), file=sys.stderr)
    if reader.skipped_bytes:
        where = ", ".join(f"{g.length} bytes at offset {g.offset} ({g.reason})"
                          for g in reader.gaps[:5])
        more = f" and {len(reader.gaps) - 5} more" if len(reader.gaps) > 5 else ""
        print(f"fleet replay: warning: skipped {reader.skipped_bytes} bytes "
              f"({reader.bad_packets} bad records) in {len(reader.gaps)} places: {where}{more}",
              file=sys.stderr)
    return 0
