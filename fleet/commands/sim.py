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
from dataclasses import dataclass
from pathlib import Path

from fleet.errors import FleetError

PLOTTED = 30  # swarms drawn in the centroid figures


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
    parser.set_defaults(func=handler)


@dataclass(frozen=True)
class Experiment:
    """Everything one `fleet sim` run needs, mission file and flags merged."""

    name: str
    field: object
    swarms: int
    robots: int
    dynamics: tuple[str, ...]
    k_gamma: float
    speed: float
    max_rate: float | None
    duration: float
    dt: float
    epsilons: tuple[float, ...]
    seed: int
    centroid_std: float
    radius: tuple[float, float]
    k_gamma_compare: tuple[float, float]
    out: Path


def _positive(name: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise FleetError(f"{name} must be a positive number, got {value:g}")
    return value


def experiment(args: argparse.Namespace) -> Experiment:
    """Merge the mission file (if any) and the flags; FleetError on a bad value."""
    from fleet.mission.spec import Mission, load_mission

    if args.mission is not None:
        mission = load_mission(args.mission)
    else:
        mission = Mission(name="paper", path=None, field={"kind": "gaussian", "std": 10.0})
    field = mission.build_field()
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
    )


def _fmt(v, spec: str = ".2f") -> str:
    return "-" if v is None else format(v, spec)


def table(summaries: dict, exp: Experiment) -> str:
    """The text table `fleet sim` prints: one block of rows per dynamics."""
    eps_cols = "".join(f"  <{e:g} m  stay" for e in exp.epsilons)
    head = f"{'dynamics':<9} {'swarms':>6}{eps_cols}  ratio med  p90   orbit m  deform m (bound)"
    lines = [head, "-" * len(head)]
    for dyn, s in summaries.items():
        cells = ""
        for e in exp.epsilons:
            row = s["epsilon"][f"{e:g}"]
            cells += f"  {row['reached']:>5.1%} {row['stays']:>5.1%}"
        first = s["epsilon"][f"{exp.epsilons[0]:g}"]
        bound = f"({2 * math.pi * exp.speed / exp.k_gamma:.2f})" if dyn == "unicycle" else ""
        lines.append(
            f"{dyn:<9} {s['swarms']:>6}{cells}  {_fmt(first.get('ratio_median')):>9}"
            f" {_fmt(first.get('ratio_p90')):>5}  {_fmt(s['orbit_radius']['median']):>7}"
            f"  {_fmt(s['deformation']['max']):>8} {bound}"
        )
    lines.append(
        f"ratio: time to the first epsilon ({exp.epsilons[0]:g} m) over (d0 - eps)/u_r, median"
        f" and 90th percentile; orbit: median over swarms of the mean centroid distance over the"
        f" last 20% of {exp.duration:g} s; deform: largest max|x_i(t) - x_i(0)|"
    )
    return "\n".join(lines)


def handler(args: argparse.Namespace) -> int:
    """Run the experiment, print the table, write summary.json and the figures."""
    import json

    import numpy as np

    from fleet.sim import dynamics as sim
    from fleet.sim import swarms
    from fleet.sim.stats import summarize

    exp = experiment(args)
    try:
        exp.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FleetError(f"{exp.out}: cannot create output folder ({exc.strerror})") from None
    pos, headings = swarms.random_swarms(
        exp.swarms, exp.robots, centroid_std=exp.centroid_std, radius=exp.radius, seed=exp.seed
    )
    record = np.arange(min(PLOTTED, exp.swarms))
    unicycle = sim.UnicycleDynamics(exp.speed, exp.k_gamma, exp.max_rate)
    models = {"free": sim.FreeDynamics(), "unicycle": unicycle}
    results, summaries = {}, {}
    for dyn in exp.dynamics:
        started = time.perf_counter()
        res = sim.simulate(exp.field, pos, models[dyn], exp.duration, headings, dt=exp.dt,
                           epsilons=exp.epsilons, record=record)
        results[dyn] = res
        summaries[dyn] = summarize(res.stats, exp.speed if dyn == "unicycle" else None)
        summaries[dyn]["seconds"] = round(time.perf_counter() - started, 2)
    print(table(summaries, exp))
    figures = [] if args.no_plots else _figures(exp, results, pos, headings)
    summary = {
        "mission": exp.name,
        "swarms": exp.swarms,
        "robots": exp.robots,
        "duration": exp.duration,
        "dt": exp.dt,
        "k_gamma": exp.k_gamma,
        "speed": exp.speed,
        "max_turn_rate": exp.max_rate,
        "seed": exp.seed,
        "centroid_std": exp.centroid_std,
        "radius": list(exp.radius),
        "epsilons": list(exp.epsilons),
        "deformation_bound": 2 * math.pi * exp.speed / exp.k_gamma,
        "dynamics": summaries,
        "figures": [p.name for p in figures],
    }
    (exp.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"wrote {exp.out}/summary.json" + (f" and {len(figures)} figures" if figures else ""))
    return 0


def _figures(exp: Experiment, results: dict, pos, headings) -> list[Path]:
    import numpy as np

    from fleet.sim import dynamics as sim
    from fleet.sim import plots, swarms

    source = np.asarray(exp.field.source, dtype=float)
    out = []
    names = {"free": ("fig3-free.png", "free dynamics (L_hat)"),
             "unicycle": ("fig5-unicycle.png",
                          f"unicycles, u_r = {exp.speed:g}, k_gamma = {exp.k_gamma:g}")}
    # Free dynamics move at |L_hat| ~ |grad sigma|, slow for a weak field (peak 1, std 10: about
    # 1/100 per second near the source), so their figures span 60 field time constants
    # 1/hessian_bound instead of the run's duration; RK4 at a tenth of that constant is ample.
    tau = 1.0 / exp.field.hessian_bound if exp.field.hessian_bound > 0 else exp.duration / 60
    free_horizon, free_dt = max(exp.duration, 60 * tau), max(exp.dt, 0.1 * tau)
    for dyn, res in results.items():
        file, title = names[dyn]
        if dyn == "free" and free_horizon > exp.duration:
            res = sim.simulate(exp.field, pos[res.record], sim.FreeDynamics(), free_horizon,
                               dt=free_dt, epsilons=exp.epsilons, record_every=free_horizon / 500,
                               record=res.record)
            title += f", over {free_horizon:g} s"
        out.append(plots.centroid_figure(res.times, res.centroids[: len(res.record)], source,
                                         exp.out / file, title, exp.epsilons))
    panels = []
    for direction, label in ((0.0, "horizontal"), (np.pi / 2, "vertical")):
        p, _ = swarms.degenerate_swarms(1, exp.robots, centroid_std=exp.centroid_std,
                                        length=2 * exp.radius[1], direction=direction,
                                        seed=exp.seed + 1)
        res = sim.simulate(exp.field, p, sim.FreeDynamics(), free_horizon, dt=free_dt,
                           epsilons=exp.epsilons, record=[0], record_every=free_horizon / 500)
        panels.append((f"nearly degenerate ({label}), free dynamics, {free_horizon:g} s",
                       res.positions[0]))
    out.append(plots.robots_figure(panels, source, exp.out / "fig4-degenerate.png"))
    # Figure 6 shows the swarm whose start is most typical: d0 nearest the median.
    d0 = np.linalg.norm(pos.mean(axis=1) - source, axis=-1)
    pick = int(np.argmin(np.abs(d0 - np.median(d0))))
    panels = []
    for k in exp.k_gamma_compare:
        dyn = sim.UnicycleDynamics(exp.speed, k, exp.max_rate)
        horizon = min(exp.duration, 120.0)
        res = sim.simulate(exp.field, pos[pick:pick + 1], dyn, horizon, headings[pick:pick + 1],
                           dt=min(exp.dt, 0.2 / k),
                           epsilons=exp.epsilons, record=[0], record_every=0.1)
        panels.append((f"k_gamma = {k:g}: deformation {res.stats.deformation[0]:.2f} m "
                       f"(bound {dyn.deformation_bound:.2f} m)", res.positions[0]))
    out.append(plots.robots_figure(panels, source, exp.out / "fig6-gain.png",
                                   "one swarm under a low and a high k_gamma"))
    return out
