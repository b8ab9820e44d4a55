"""One `fleet sim` experiment: many random swarms under the paper's dynamics, their statistics
and the summary table (section 4 of the paper).

`Experiment` holds everything a run needs (the command line merges a mission file and flags
into one); `run` simulates it and returns the per-dynamics results and summaries; `table` is the
text `fleet sim` prints and `summary` the JSON it writes.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fleet.core import wind as air
from fleet.sim import dynamics as sim
from fleet.sim import swarms
from fleet.sim.adaptive import simulate_adaptive
from fleet.sim.outages import Outage, simulate_outages
from fleet.sim.sampled import SampledLaw, simulate_sampled
from fleet.sim.stats import summarize
from fleet.sim.wind import SimWind

PLOTTED = 30  # swarms drawn in the centroid figures
INTEGRATORS = ("auto", "rk45", "rk4")  # of the continuous law ([sim] integrator)
OUTAGE_ROW = "outages"  # the row of the unicycles with drop-outs and late joins


@dataclass(frozen=True)
class Experiment:
    """Everything one `fleet sim` run needs, mission file and flags merged. Metres, seconds,
    radians; `field` a fleet.core.fields Field with a known source."""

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
    outages: tuple[Outage, ...] = ()
    rejoin: str = "gate"
    heading: str = "wrapped"  # the unicycles' heading error (fleet.sim.dynamics)
    feed_forward: str = "none"  # the unicycles' feed-forward of omega_d (fleet.core.feedforward)
    start: tuple[np.ndarray, np.ndarray] | None = None  # given swarms, else random ones
    start_file: str | None = None  # where `start` came from (--initial)
    law: SampledLaw | None = None  # the unicycles under the sampled law with noise, else None
    integrator: str = "auto"  # of the continuous law: one of INTEGRATORS
    gradient: str = "paper"  # how L_hat is formed (fleet.core.seeking.GRADIENTS)
    rtol: float = 1e-9  # rk45's tolerance, relative and absolute
    wind: SimWind | None = None  # the unicycles fly in it (fleet.sim.wind); free dynamics not
    steer: str = "course"  # the unicycles' steering in wind (fleet.core.steering)

    def bound_speeds(self, pos: np.ndarray) -> float | np.ndarray:
        """The speed of the straight-line bound: the airspeed, or in wind (S, 1) the ground
        speed the steady wind at the start allows from each swarm's centroid to the source."""
        if self.wind is None:
            return self.speed
        line = np.asarray(self.field.source, dtype=float) - pos.mean(axis=1)
        u = line / np.maximum(np.hypot(line[:, 0], line[:, 1]), 1e-12)[:, None]
        steady = self.wind.mean(0.0)
        return np.array([[air.ground_speed(row, steady, self.speed)] for row in u])

    @property
    def method(self) -> str:
        """The integrator the continuous law flies with, "rk45" or "rk4". "auto" is rk45
        without a feed-forward; with one, rk4: the estimate is a filter ticking once per fixed
        step of dt, and the exact omega_d grows without bound as the swarm closes on the point
        where L_hat vanishes, where the adaptive steps would shrink with it."""
        if self.integrator != "auto":
            return self.integrator
        return "rk45" if self.feed_forward == "none" else "rk4"

    def unicycle(self, k_gamma: float | None = None) -> sim.UnicycleDynamics:
        """The unicycle dynamics of this experiment (with another gain, for Figure 6)."""
        return sim.UnicycleDynamics(self.speed, self.k_gamma if k_gamma is None else k_gamma,
                                    self.max_rate, heading=self.heading,
                                    feed_forward=self.feed_forward, gradient=self.gradient,
                                    wind=self.wind, steer=self.steer)

    def initial(self) -> tuple[np.ndarray, np.ndarray]:
        """The swarms: positions (S, N, 2) metres and headings (S, N) radians, the given ones
        or random ones."""
        if self.start is not None:
            return self.start
        return swarms.random_swarms(self.swarms, self.robots, centroid_std=self.centroid_std,
                                    radius=self.radius, seed=self.seed)


def run(exp: Experiment) -> tuple[dict, dict, np.ndarray, np.ndarray]:
    """Simulate every dynamics of `exp`; returns (results, summaries) by dynamics name and the
    initial positions and headings."""
    pos, headings = exp.initial()
    record = np.arange(min(PLOTTED, exp.swarms))
    models = {"free": sim.FreeDynamics(gradient=exp.gradient), "unicycle": exp.unicycle()}
    results, summaries = {}, {}
    for dyn in exp.dynamics:
        started = time.perf_counter()
        res, searching = fly(exp, pos, headings, models[dyn],
                             exp.law if dyn == "unicycle" else None, record)
        results[dyn] = res
        summaries[dyn] = summarize(res.stats, exp.bound_speeds(pos) if dyn == "unicycle"
                                   else None)
        summaries[dyn]["seconds"] = round(time.perf_counter() - started, 2)
        if res.consensus is not None:
            worst, split = np.degrees(res.consensus["worst_angle"]), res.consensus["split"]
            summaries[dyn]["consensus"] = {"worst_angle_deg": {
                "median": float(np.median(worst)), "p90": float(np.percentile(worst, 90)),
                "max": float(worst.max())},
                "split": {"swarms": float(np.mean(split > 0)), "mean_time": float(np.mean(split))}}
        if searching is not None:
            summaries[dyn]["searching"] = {"mean": float(searching.mean()),
                                           "median": float(np.median(searching))}
    if exp.outages:
        started = time.perf_counter()
        wrapped = sim.UnicycleDynamics(exp.speed, exp.k_gamma, exp.max_rate, heading="wrapped",
                                       gradient=exp.gradient, wind=exp.wind, steer=exp.steer)
        res = simulate_outages(exp.field, pos, headings, wrapped, exp.duration, exp.outages,
                               exp.rejoin, dt=exp.dt, epsilons=exp.epsilons)
        results[OUTAGE_ROW] = res
        summaries[OUTAGE_ROW] = summarize(res.stats, exp.bound_speeds(pos))
        summaries[OUTAGE_ROW]["seconds"] = round(time.perf_counter() - started, 2)
        summaries[OUTAGE_ROW]["outages"] = [vars(o) | {"robot": o.robot + 1} for o in exp.outages]
        summaries[OUTAGE_ROW]["rejoin"] = exp.rejoin
    return results, summaries, pos, headings


def fly(exp: Experiment, pos: np.ndarray, headings: np.ndarray, dyn, law: SampledLaw | None,
        record=()) -> tuple[sim.SimResult, np.ndarray | None]:
    """The swarms (pos, headings) of `exp` under `dyn`: through the sampled law `law`, or
    the continuous one when it is None. Returns the result and, for the sampled law, the
    fraction of the run each swarm searched (else None)."""
    if law is not None:
        return simulate_sampled(exp.field, pos, headings, dyn, law, exp.duration,
                                epsilons=exp.epsilons, record=record)
    if exp.method == "rk45":
        return simulate_adaptive(exp.field, pos, dyn, exp.duration, headings, rtol=exp.rtol,
                                 atol=exp.rtol, epsilons=exp.epsilons, record=record), None
    return sim.simulate(exp.field, pos, dyn, exp.duration, headings, dt=exp.dt,
                        epsilons=exp.epsilons, record=record), None


def _fmt(v, spec: str = ".2f") -> str:
    return "-" if v is None else format(v, spec)


def table(summaries: dict, exp: Experiment) -> str:
    """The text table `fleet sim` prints: one block of rows per dynamics."""
    eps_cols = "".join(f"  <{e:g} m  stay" for e in exp.epsilons)
    head = f"{'dynamics':<17} {'swarms':>6}{eps_cols}  ratio med  p90   orbit m  deform m (bound)"
    lines = [head, "-" * len(head)]
    for dyn, s in summaries.items():
        cells = ""
        for e in exp.epsilons:
            row = s["epsilon"][f"{e:g}"]
            cells += f"  {row['reached']:>5.1%} {row['stays']:>5.1%}"
        first = s["epsilon"][f"{exp.epsilons[0]:g}"]
        bound = f"({exp.unicycle().deformation_bound:.2f})" if dyn == "unicycle" else ""
        dyn = f"{dyn}/{exp.rejoin}" if dyn == OUTAGE_ROW else dyn
        lines.append(
            f"{dyn:<17} {s['swarms']:>6}{cells}  {_fmt(first.get('ratio_median')):>9}"
            f" {_fmt(first.get('ratio_p90')):>5}  {_fmt(s['orbit_radius']['median']):>7}"
            f"  {_fmt(s['deformation']['max']):>8} {bound}"
        )
    lines.append(
        f"ratio: time to the first epsilon ({exp.epsilons[0]:g} m) over (d0 - eps)/"
        + ("u_r" if exp.wind is None else "g, g the ground speed the wind leaves along the line")
        + ", median"
        f" and 90th percentile; orbit: median over swarms of the mean centroid distance over the"
        f" last 20% of {exp.duration:g} s; deform: largest max|x_i(t) - x_i(0)|; unicycles"
        f" with the {exp.heading} heading error, feed-forward {exp.feed_forward}"
        + {"paper": "", "curvature": ", L_hat less its curvature term",
           "crosswind": ", L_hat less its curvature across the wind",
           "whitened": ", L_hat whitened by the formation",
           "whitened-curvature": ", L_hat less its curvature term and whitened"}[exp.gradient]
        + ("" if exp.wind is None else f"; in wind {_wind_text(exp.wind)}, steering the "
           f"{exp.steer}")
        + ("" if exp.law is not None else f"; {integrator_text(exp)}")
        + ("" if exp.law is None else "; " + law_text(exp.law))
        + ("" if exp.start_file is None else f"; swarms from {exp.start_file}")
    )
    return "\n".join(lines)


def _wind_text(w: SimWind) -> str:
    """The wind of a table's foot: speed and origin, its turn and gusts."""
    text = air.describe(w.steady)
    if w.turn_rate:
        text += f" veering {-math.degrees(w.turn_rate):g} deg/s"
    if w.gust:
        text += f", gusts {w.gust:g} m/s over {w.tau:g} s"
    return text


def integrator_text(exp: Experiment) -> str:
    """One phrase naming how the continuous law was integrated."""
    outages = f", the {OUTAGE_ROW} row RK4 at {exp.dt:g} s" if exp.outages else ""
    if exp.method == "rk45":
        return f"adaptive Dormand-Prince 5(4) at rtol {exp.rtol:g}{outages}"
    return f"RK4 at {exp.dt:g} s"


def law_text(law: SampledLaw) -> str:
    """One phrase naming the sampled law: its rate, noise, filter and search."""
    g = law.guidance
    c = law.comms
    if c is not None:
        heard = {"all": "everyone", "range": f"within {c.range:g} m",
                 "knn": f"the {c.k} nearest"}[c.model]
        return (f"unicycles sampled at {1 / law.tick:g} Hz, reading noise std {g.noise_std:g}, "
                f"each its own m_d by consensus with {heard}, {c.rounds} rounds a tick, "
                f"{c.loss:.0%} of messages lost, {'warm' if c.warm else 'cold'} starts")
    return (f"unicycles sampled at {1 / law.tick:g} Hz, reading noise std {g.noise_std:g}, "
            f"L_hat turned by up to {np.degrees(g.heading_noise):g} deg, filter {g.filter}, "
            f"search {g.search}")


def _comms(comms) -> dict:
    """The consensus settings for JSON (an unlimited range is null, as JSON has no infinity)."""
    out = dict(vars(comms))
    out["range"] = None if np.isinf(comms.range) else comms.range
    return out


def summary(exp: Experiment, summaries: dict, figures: list[Path],
            results: dict | None = None) -> dict:
    """The summary.json of a run: the experiment, every dynamics' statistics and, given the
    `results`, every swarm's (fleet.sim.initial.per_swarm)."""
    from fleet.sim.initial import per_swarm

    return {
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
        "deformation_bound": exp.unicycle().deformation_bound,
        "heading": exp.heading,
        "feed_forward": exp.feed_forward,
        "gradient": exp.gradient,
        "integrator": None if exp.law is not None else exp.method,
        "rtol": exp.rtol if exp.law is None and exp.method == "rk45" else None,
        "initial": exp.start_file,
        "sampled": None if exp.law is None else {
            "rate_hz": 1 / exp.law.tick, "noise_std": exp.law.guidance.noise_std,
            "heading_noise_deg": float(np.degrees(exp.law.guidance.heading_noise)),
            "filter": exp.law.guidance.filter, "search": exp.law.guidance.search,
            "noise_seed": exp.law.seed,
            "estimation": "central" if exp.law.comms is None else "consensus",
            "comms": None if exp.law.comms is None else _comms(exp.law.comms)},
        "dynamics": summaries,
        "figures": [p.name for p in figures],
        "per_swarm": {dyn: per_swarm(res.stats, None if dyn == "free" else exp.speed)
                      for dyn, res in (results or {}).items()},
    }
