"""`fleet replay FILE.tlog`: rebuild a Rerun recording from a telemetry log, on its own clock.

Decodes the vehicles (by system id), their positions, headings, modes, arming, link gaps and
field readings, and the turn commands the station sent; with the mission (run.json beside the
tlog, or --mission) it re-runs the controller on the recorded telemetry and logs "recorded" vs
"recomputed" commands (--k-gamma / --profile for what-if). --to udp:HOST:PORT re-streams the
vehicles' packets as live MAVLink instead (like mavplayback), paced by --speed.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="replay a telemetry log (.tlog) into a Rerun recording",
                       description=__doc__.splitlines()[0])
    p.add_argument("tlog", type=Path, help="a session.tlog (or any MAVProxy/QGC .tlog)")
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


def recorded_mission(tlog: Path, mission_file: Path | None):
    """The mission to recompute with: --mission, else run.json's mission_text, else None."""
    from fleet.errors import MissionError
    from fleet.mission.spec import load_mission, parse_mission

    if mission_file is not None:
        return load_mission(mission_file)
    manifest = tlog.parent / "run.json"
    if not manifest.is_file():
        return None
    try:
        data = json.loads(manifest.read_text())
        text = data["mission_text"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise MissionError(f"{manifest}: no readable mission_text ({exc}); "
                           "pass --mission FILE") from None
    source = data.get("mission_file")
    return parse_mission(text, Path(source) if source else manifest)


def replay(tlog: Path, out: Path, mission=None, k_gamma=None, profile=None, speed: float = 0.0,
           viewer: bool = False, to: tuple[str, int] | None = None):
    """Replay `tlog` into the recording `out`; returns (ReplaySummary, TlogReader, streamer)."""
    from fleet.record.recorder import Recorder
    from fleet.replay.reader import TlogReader
    from fleet.replay.replayer import Replayer
    from fleet.replay.stream import Pacer, UdpStreamer
    from fleet.station.session import map_extent

    reader = TlogReader(tlog)
    reader.check()
    kwargs: dict = {}
    if mission is not None:
        field = mission.build_field()
        source = field.source
        kwargs = dict(field=field, extent=map_extent(mission),
                      source=None if source is None else (float(source[0]), float(source[1])),
                      epsilon=mission.run.epsilon)
    pacer = Pacer(speed)
    streamer = UdpStreamer(to) if to is not None else None
    with Recorder(out, recording_name=f"replay of {tlog}", viewer=viewer, batch=speed == 0,
                  **kwargs) as rec:
        if rec.viewer_note:
            print(rec.viewer_note)
        replayer = Replayer(rec, mission, k_gamma=k_gamma, profile=profile)
        try:
            for ts, msg in reader:
                pacer.wait(ts)
                if streamer is not None:
                    streamer.send(msg)
                replayer.feed(ts, msg)
        finally:
            if streamer is not None:
                streamer.close()
        summary = replayer.finish()
    return summary, reader, streamer


def main(args: argparse.Namespace) -> int:
    from fleet.errors import FleetError
    from fleet.replay.stream import parse_address

    if args.speed is not None and args.speed < 0:
        raise FleetError(f"--speed {args.speed:g}: expected 0 (as fast as possible) or more")
    if args.k_gamma is not None and not args.k_gamma > 0:
        raise FleetError(f"--k-gamma {args.k_gamma:g}: expected a positive gain (1/s)")
    to = parse_address(args.to) if args.to else None
    speed = args.speed if args.speed is not None else (1.0 if to else 0.0)
    mission = recorded_mission(args.tlog, args.mission)
    if mission is None and (args.k_gamma is not None or args.profile is not None):
        raise FleetError("--k-gamma/--profile need the mission: no run.json beside "
                         f"{args.tlog}; pass --mission FILE")
    out = args.out if args.out is not None else args.tlog.with_suffix(".replay.rrd")
    if not out.parent.is_dir():
        raise FleetError(f"--out {out}: folder {out.parent} does not exist")
    summary, reader, streamer = replay(args.tlog, out, mission, args.k_gamma, args.profile,
                                      speed, args.viewer, to)
    vehicles = ", ".join(f"v{i}" for i in summary.vehicles) or "none"
    text = (f"{args.tlog}: {reader.packets} packets, {len(summary.vehicles)} vehicles "
            f"({vehicles}), {summary.duration:.1f} s of vehicle time ({summary.wall_span:.1f} s "
            f"recorded), {summary.ticks} command ticks, {reader.skipped_bytes} bytes skipped")
    if mission is not None:
        text += f"; recomputed with mission {mission.name}"
    if streamer is not None:
        text += f"; {streamer.sent} packets streamed to {args.to}"
    print(text + f"; recording: {out}")
    if reader.skipped_bytes:
        where = ", ".join(f"{g.length} bytes at offset {g.offset} ({g.reason})"
                          for g in reader.gaps[:5])
        more = f" and {len(reader.gaps) - 5} more" if len(reader.gaps) > 5 else ""
        print(f"fleet replay: warning: skipped {reader.skipped_bytes} bytes "
              f"({reader.bad_packets} bad records) in {len(reader.gaps)} places: {where}{more}",
              file=sys.stderr)
    return 0
