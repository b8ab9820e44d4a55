"""`fleet sim [MISSION]`: the paper's numerical experiments offline, without MAVLink.

Many random swarms at once under free or constant-speed unicycle dynamics; prints a summary
table and writes PNG plots (the paper's Figures 3-6) and summary.json to an output directory.
The mission file's [field], [control] (k_gamma, speed, max_turn_rate), [run] (duration) and
[sim] sections set the experiment; flags override them.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from fleet.errors import FleetError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `sim` subcommand to the CLI."""
    parser = subparsers.add_parser(
        "sim", help="simulate many swarms offline (the paper's experiments)", description=__doc__
    )
    parser.add_argument("mission", nargs="?", type=Path, help="mission TOML file")
    parser.add_argument("--swarms", type=int, help="number of random swarms")
    parser.add_argument("--dynamics", choices=("free", "unicycle", "both"))
    parser.add_argument("--k-gamma", type=float, help="turn gain k_gamma, 1/s")
    parser.add_argument("--speed", type=float, help="unicycle speed u_r, m/s")
    parser.add_argument("--duration", type=float, help="simulated seconds")
    parser.add_argument("--dt", type=float, help="RK4 step, seconds")
    parser.add_argument("--epsilon", type=float, action="append",
                        help="source neighbourhood radius in metres (repeatable)")
    parser.add_argument("--seed", type=int, help="random seed of the swarms")
    parser.add_argument("--out", type=Path, help="output folder (default runs/sim-<timestamp>)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument("--outage", action="append", default=[], metavar="ROBOT:START[:END]",
                        help="robot ROBOT (1-based, in every swarm) out of contact from START to "
                        "END s (END left out: lost for good; START 0: a late joiner); adds a "
                        "row of wrapped-heading unicycles with these outages (repeatable)")
    parser.add_argument("--rejoin", choices=("gate", "immediate"), default="gate",
                        help="a robot back in contact enters the sums once inside the formation "
                        "(gate, as the station) or at once (immediate)")
    parser.set_defaults(func=handler)


def _positive(name: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise FleetError(f"{name} must be a positive number, got {value:g}")
    return value


def experiment(args: argparse.Namespace):
    """Merge the mission file (if any) and the flags into a fleet.sim.experiment.Experiment;
    FleetError on a bad value."""
    from fleet.mission.check import load_mission
    from fleet.mission.spec import Mission
    from fleet.sim.experiment import Experiment

    if args.mission is not None:
        mission = load_mission(args.mission)
    else:
        mission = Mission(name="paper", path=None, field={"kind": "gaussian", "std": 10.0})
    field = mission.field_model
    if field.source is None:
        raise FleetError("the field has no known source; fleet sim needs one to measure distance")
    sim, control = mission.sim, mission.control

    def pick(flag, default):
        return default if flag is None else flag

    swarms = pick(args.swarms, sim.swarms)
    if swarms < 1:
        raise FleetError(f"--swarms must be at least 1, got {swarms}")
    dynamics = pick(args.dynamics, sim.dynamics)
    epsilons = tuple(args.epsilon) if args.epsilon else sim.epsilons
    for e in epsilons:
        _positive("--epsilon", e)
    rate = control.max_turn_rate
    outages = tuple(_outage(text, sim.robots) for text in args.outage)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Experiment(
        name=mission.name,
        field=field,
        swarms=swarms,
        robots=sim.robots,
        dynamics=("free", "unicycle") if dynamics == "both" else (dynamics,),
        k_gamma=_positive("--k-gamma", pick(args.k_gamma, control.k_gamma)),
        speed=_positive("--speed", pick(args.speed, control.speed)),
        max_rate=None if math.isinf(rate) else rate,
        duration=_positive("--duration", pick(args.duration, mission.run.duration)),
        dt=_positive("--dt", pick(args.dt, sim.dt)),
        epsilons=epsilons,
        seed=pick(args.seed, sim.seed),
        centroid_std=sim.centroid_std,
        radius=sim.radius,
        k_gamma_compare=sim.k_gamma_compare,
        out=args.out if args.out is not None else Path(mission.run.out) / f"sim-{stamp}",
        outages=outages, rejoin=args.rejoin,
    )


def _outage(text: str, robots: int):
    """--outage ROBOT:START[:END] as a fleet.sim.outages.Outage; FleetError naming it."""
    from fleet.sim.outages import Outage

    parts = text.split(":")
    try:
        robot, start = int(parts[0]), float(parts[1])
        end = float(parts[2]) if len(parts) > 2 else math.inf
        if len(parts) > 3 or not 1 <= robot <= robots or not 0 <= start < end:
            raise ValueError
    except (IndexError, ValueError):
        raise FleetError(f"--outage {text!r}: expected ROBOT:START[:END] with ROBOT in "
                         f"1..{robots} and 0 <= START < END seconds") from None
    return Outage(robot - 1, start, end)


def handler(args: argparse.Namespace) -> int:
    """Run the experiment, print the table, write summary.json and the figures."""
    import json

    from fleet.sim import experiment as ex

    exp = experiment(args)
    try:
        exp.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FleetError(f"{exp.out}: cannot create output folder ({exc.strerror})") from None
    results, summaries, pos, headings = ex.run(exp)
    print(ex.table(summaries, exp))
    figures = []
    if not args.no_plots:
        from fleet.sim.figures import figures as draw

        figures = draw(exp, results, pos, headings)
    summary = ex.summary(exp, summaries, figures)
    (exp.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"wrote {exp.out}/summary.json" + (f" and {len(figures)} figures" if figures else ""))
    return 0
