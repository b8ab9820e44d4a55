"""`fleet run MISSION`: fly a mission against fake vehicles or the endpoints it names.

Writes runs/<mission>-<timestamp>/ with session.rrd (Rerun), session.tlog (MAVLink, both
directions), fakes.log when fakes are used, and run.json (the manifest: mission text, versions,
seeds, endpoints, start and end times, the summary).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="fly a mission (fake vehicles, SITL or real aircraft)",
                       description=__doc__.splitlines()[0])
    p.add_argument("mission", type=Path, help="mission file (TOML)")
    p.add_argument("--out", type=Path, default=None,
                   help="folder for the run folder (default: the mission's [run] out, 'runs')")
    p.add_argument("--viewer", action="store_true",
                   help="also show the recording live in the Rerun viewer")
    p.add_argument("--base-port", type=int, default=None,
                   help="first UDP port of the fakes (overrides [vehicles] base_port)")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from fleet.api.flights import fly
    from fleet.errors import FleetError
    from fleet.mission.check import check_base_port, load_mission
    from fleet.records import EventKind

    mission = load_mission(args.mission)
    if args.base_port is not None:
        check_base_port(args.base_port, mission.swarm.count,
                        lambda key, msg: FleetError(f"--base-port: {msg}"))
    out = args.out if args.out is not None else Path(mission.run.out)

    def show(event) -> None:
        if args.quiet or event.kind is EventKind.ACCEPTED:
            return
        when = "  setup  " if math.isnan(event.t_vehicle) else f"{event.t_vehicle:7.1f} s"
        print(f"[{when}] {event.level:5s} {event.text}", file=sys.stderr, flush=True)

    run = fly(mission, out, viewer=args.viewer, base_port=args.base_port, on_event=show)
    run_dir, summary = run.folder, run.summary
    for line in summary.lines():
        print(line)
    print(f"recording: {run_dir / 'session.rrd'}  (open it with: fleet view "
          f"{run_dir / 'session.rrd'})")
    networks = json.loads((run_dir / "run.json").read_text()).get("networks", [])
    logs = [n["tlog"] for n in networks] or ["session.tlog"]
    print(("telemetry log: " if len(logs) == 1 else "telemetry logs (one per network): ")
          + ", ".join(str(run_dir / name) for name in logs))
    return 0 if summary.converged else 1
