"""`fleet sim [MISSION]`: the paper's numerical experiments offline, without MAVLink.

Many random swarms at once under free or constant-speed unicycle dynamics; prints a summary
table and writes PNG plots (the paper's Figures 3-6) and summary.json to an output directory.
The mission file's [field], [control] (k_gamma, speed, max_turn_rate), [run] (duration) and
[sim] sections set the experiment; flags override them.
"""

from __future__ import annotations

import argparse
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
    parser.add_argument("--initial", type=Path, metavar="FILE.npz",
                        help="fly exactly these swarms: arrays positions (S, N, 2) m, headings "
                        "(S, N) rad, optional field (the [field] table as JSON)")
    _law_flags(parser)
    _sensor_flags(parser)
    parser.set_defaults(func=handler)


def _law_flags(parser: argparse.ArgumentParser) -> None:
    """The flags of the law: its heading error, feed-forward and L_hat, and its integration."""
    parser.add_argument("--heading", choices=("wrapped", "augmented"),
                        help="the unicycles' heading error: wrapped into (-pi, pi] as the "
                        "station flies (default), or the paper's augmented eq. 9 from delta(0)")
    parser.add_argument("--feed-forward", choices=("none", "estimate", "exact"),
                        help="omega_i = -k_gamma delta_i + A: none (the paper's A = 0), "
                        "estimate (A from the turn of m_d, as the station) or exact (omega_d)")
    parser.add_argument("--gradient", choices=("paper", "curvature", "crosswind", "whitened",
                                                "whitened-curvature"),
                        help="L_hat as eq. 4 (paper), less its curvature term (curvature: "
                        "the swarm closes on the source, not where its formation's L_hat "
                        "vanishes), less its curvature across the wind (crosswind: a plume's; "
                        "eq. 4 in a calm), whitened by the formation's shape (whitened: "
                        "along the gradient for an elongated swarm), or both the first and the "
                        "last (whitened-curvature)")
    parser.add_argument("--integrator", choices=("auto", "rk45", "rk4"),
                        help="the continuous law's integrator: adaptive Dormand-Prince 5(4) per "
                        "swarm (rk45, to --rtol; agrees with a tight solve_ivp swarm by swarm), "
                        "fixed-step RK4 (rk4, faster), or auto (rk45 without a feed-forward, "
                        "rk4 with one)")
    parser.add_argument("--rtol", type=float, help="rk45's tolerance (default [sim] rtol, "
                        "1e-9)")
    parser.add_argument("--dt", type=float, help="RK4 step, seconds (--integrator rk4, the "
                        "feed-forward estimate's tick, and the outage rows)")


def _sensor_flags(parser: argparse.ArgumentParser) -> None:
    """The flags of the sampled law's sensor, filter and search, and of --compare."""
    parser.add_argument("--noise-std", type=float, metavar="STD",
                        help="Gaussian noise on every reading, field units (default [sensor] "
                        "noise_std); the unicycles then fly the law sampled at [control] "
                        "rate_hz, as the station does")
    parser.add_argument("--heading-noise", type=float, metavar="DEG",
                        help="turn L_hat by an angle uniform in +-DEG degrees at every tick")
    parser.add_argument("--filter", choices=("none", "kalman"),
                        help="L_hat as read (none) or the noise-robust estimate (kalman)")
    parser.add_argument("--search", choices=("none", "square"),
                        help="where no gradient stands out of the noise: drift (none) or fly "
                        "an expanding square (square)")
    parser.add_argument("--sampled", action="store_true", default=None,
                        help="the sampled law even without noise, filter or search")
    parser.add_argument("--estimation", choices=("central", "consensus"),
                        help="one m_d from every robot's reading (central, the paper's) or "
                        "each robot its own by consensus with the robots it hears (consensus; "
                        "the sampled law); default [control] estimation")
    parser.add_argument("--comms-model", choices=("all", "range", "knn"),
                        help="who hears whom under consensus: everyone, within --comms-range, "
                        "or the --k nearest (default [comms] model)")
    parser.add_argument("--comms-range", type=float, metavar="M",
                        help="metres a robot hears others within (--comms-model range)")
    parser.add_argument("--k", type=int, help="neighbours each robot hears (--comms-model knn)")
    parser.add_argument("--rounds", type=int, help="consensus rounds per control tick")
    parser.add_argument("--comms-loss", type=float, metavar="P",
                        help="the chance a message between two robots is lost, per round")
    parser.add_argument("--compare", action="store_true",
                        help="also fly the baselines of what this run adds: the same swarms "
                        "without the feed-forward, and at 0-2 times the noise with the raw and "
                        "the robust L_hat (feedforward.png, noise.png, summary.json 'compare')")


def experiment(args: argparse.Namespace):
    """Merge the mission file (if any) and the flags into a fleet.sim.experiment.Experiment
    (fleet.api.experiment_for); FleetError on a bad value."""
    from fleet.api.studies import experiment_for
    from fleet.mission.check import load_mission
    from fleet.mission.files import open_bounded
    from fleet.sim.outages import parse_outage

    mission = load_mission(args.mission) if args.mission is not None else None
    if args.initial is not None:  # a regular file under its cap, before numpy opens it
        open_bounded(args.initial, "initial-swarms file").close()
    robots = mission.sim.robots if mission is not None else 5
    return experiment_for(
        mission, swarms=args.swarms, dynamics=args.dynamics, epsilons=args.epsilon or None,
        k_gamma=args.k_gamma, speed=args.speed, duration=args.duration, dt=args.dt,
        seed=args.seed, outages=tuple(parse_outage(text, robots, "--outage")
                                     for text in args.outage),
        rejoin=args.rejoin, heading=args.heading,
        feed_forward=args.feed_forward, initial=args.initial, out=args.out,
        noise_std=args.noise_std, heading_noise_deg=args.heading_noise, filter=args.filter,
        search=args.search, sampled=args.sampled, integrator=args.integrator, rtol=args.rtol,
        gradient=args.gradient, comms=_comms(args, mission))


def _comms(args: argparse.Namespace, mission):
    """The consensus settings of the mission's [comms] and the flags over them; False for the
    central law (--estimation central, or neither the mission nor the flags ask consensus);
    FleetError on a bad value."""
    from dataclasses import replace

    from fleet.core.consensus import CommsConfig
    from fleet.mission.layers import comms_config

    asked = (args.estimation or (mission.control.estimation if mission is not None
                                 else "central"))
    if asked == "central":
        return False
    base = (comms_config(mission.replace({"control.estimation": "consensus"}))
            if mission is not None else CommsConfig())
    given = {"model": args.comms_model, "range": args.comms_range, "k": args.k,
             "rounds": args.rounds, "loss": args.comms_loss}
    try:
        return replace(base, **{k: v for k, v in given.items() if v is not None})
    except ValueError as exc:
        raise FleetError(f"{exc} (--comms-model, --comms-range, --k, --rounds, --comms-loss)"
                         ) from None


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
    compared = {}
    if args.compare:
        from fleet.sim.beyond import compare

        compared, more = compare(exp, results, pos, headings, draw=not args.no_plots)
        figures += more
        if not compared:
            print("--compare: nothing to compare (no feed-forward, no reading noise)")
    summary = ex.summary(exp, summaries, figures, results)
    if compared:
        summary["compare"] = compared
    (exp.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"wrote {exp.out}/summary.json" + (f" and {len(figures)} figures" if figures else ""))
    return 0
