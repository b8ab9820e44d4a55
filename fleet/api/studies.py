"""`simulate`: the paper's numerical experiment (`fleet sim`) as a function."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fleet.errors import FleetError
from fleet.mission.ranges import RANGES
from fleet.mission.spec import Mission
from fleet.sim import experiment as ex
from fleet.sim.outages import Outage
from fleet.sim.wind import SimWind

PAPER = Mission(name="paper", path=None, field={"kind": "gaussian", "std": 10.0})


@dataclass(frozen=True)
class SimResult:
    """One experiment's results.

    experiment: everything it ran with (fleet.sim.experiment.Experiment). summaries: dynamics
    name -> its statistics (what `fleet sim` prints and writes to summary.json). results:
    dynamics name -> the simulator's arrays (fleet.sim.dynamics: per-swarm times to each
    epsilon, final distances, ...). positions (S, N, 2) metres and headings (S, N) radians:
    the swarms it started from. table: the text `fleet sim` prints.
    """

    experiment: ex.Experiment
    summaries: dict
    results: dict
    positions: np.ndarray
    headings: np.ndarray

    @property
    def table(self) -> str:
        return ex.table(self.summaries, self.experiment)

    def summary(self, figures: list[Path] = ()) -> dict:
        """The JSON summary `fleet sim` writes (naming `figures` if drawn)."""
        return ex.summary(self.experiment, self.summaries, list(figures), self.results)


def _positive(name: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise FleetError(f"{name} must be a positive number, got {value:g}")
    return value


def experiment_for(mission: Mission | None = None, *, swarms: int | None = None,
                   dynamics: str | None = None, epsilons=None, k_gamma: float | None = None,
                   speed: float | None = None, duration: float | None = None,
                   dt: float | None = None, seed: int | None = None,
                   outages: tuple[Outage, ...] = (), rejoin: str = "gate",
                   heading: str | None = None, feed_forward: str | None = None,
                   initial=None, noise_std: float | None = None,
                   heading_noise_deg: float | None = None, filter: str | None = None,
                   search: str | None = None, sampled: bool | None = None,
                   integrator: str | None = None, rtol: float | None = None,
                   gradient: str | None = None, out: Path | None = None,
                   comms=None) -> ex.Experiment:
    """The experiment of `mission`'s [field], [control], [run] and [sim] (default: the paper's
    Gaussian of std 10), each keyword overriding its value (k_gamma 1/s, speed m/s, duration
    and dt s, epsilons m, heading "wrapped" or "augmented", feed_forward "none", "estimate"
    or "exact"; noise_std field units and heading_noise_deg degrees of the sampled law's
    sensor, filter "none" or "kalman", search "none" or "square", sampled: the sampled law
    even without noise; fleet.sim.sampled; integrator "auto", "rk45" or "rk4" and rk45's
    rtol, for the continuous law; gradient, how L_hat is formed, fleet.core.gradients).
    `initial`: the swarms to fly, an .npz file (fleet.sim.initial: its field, when it has one,
    replaces the mission's) or (positions (S, N, 2) m, headings (S, N) rad); their count and
    size replace swarms and [sim] robots. `comms` (a fleet.core.consensus.CommsConfig): each
    unicycle its own m_d by consensus, on the sampled law; None: as [control] estimation says;
    False: the central law. FleetError on a bad value."""
    mission = PAPER if mission is None else mission
    start, start_file = None, None
    if initial is not None:
        mission, start, start_file = _with_initial(mission, initial)
    field = mission.field_model
    if field.source is None:
        raise FleetError("the field has no known source; fleet sim needs one to measure distance")
    sim, control = mission.sim, mission.control
    heading, feed = _heading_and_feed(mission, heading, feed_forward)
    gradient = _gradient(mission, gradient, heading, feed)

    count, kind = _count_and_kind(mission, swarms, dynamics, start)
    eps = tuple(epsilons) if epsilons else sim.epsilons
    for e in eps:
        _positive("--epsilon", e)
    rate = control.max_turn_rate
    stamp = time.strftime("%Y%m%d-%H%M%S")
    law = _sampled_law(mission, noise_std, heading_noise_deg, filter, search, sampled, gradient,
                       comms)
    _continuous_only(law, heading, feed, outages)
    method = _integrator(mission, integrator, feed)
    return ex.Experiment(
        name=mission.name, field=field, swarms=count,
        robots=sim.robots if start is None else start[0].shape[1],
        dynamics=("free", "unicycle") if kind == "both" else (kind,),
        k_gamma=_positive("--k-gamma", _pick(k_gamma, control.k_gamma)),
        speed=_positive("--speed", _pick(speed, control.speed)),
        max_rate=None if math.isinf(rate) else rate,
        duration=_positive("--duration", _pick(duration, mission.run.duration)),
        dt=_positive("--dt", _pick(dt, sim.dt)), epsilons=eps, seed=_pick(seed, sim.seed),
        centroid_std=sim.centroid_std, radius=sim.radius, k_gamma_compare=sim.k_gamma_compare,
        out=out if out is not None else Path(mission.run.out) / f"sim-{stamp}",
        outages=tuple(outages), rejoin=rejoin, heading=heading, feed_forward=feed, start=start,
        start_file=start_file, law=law, integrator=method, gradient=gradient,
        rtol=_tolerance(_pick(rtol, sim.rtol)), wind=_wind(mission, heading, feed),
        steer=mission.control.steer)


def _wind(mission: Mission, heading: str, feed: str) -> SimWind | None:
    """The unicycles' wind: the mission's [vehicles] wind, gust, gust_tau and wind_turn (the
    fakes' own, fleet.sim.wind; veering clockwise is a negative turn in the paper's angles),
    None when calm; FleetError with another `heading` error than the wrapped one or a `feed`
    forward, which fly no wind."""
    v = mission.vehicles
    if v.wind == (0.0, 0.0) and not v.gust:
        return None
    if heading != "wrapped" or feed != "none":
        raise FleetError(f"fleet sim flies wind ([vehicles] wind, gust) with the wrapped heading "
                         f"error and no feed-forward, not heading {heading!r} with feed_forward "
                         f"{feed!r}")
    return SimWind(steady=(float(v.wind[0]), float(v.wind[1])),
                   turn_rate=-math.radians(v.wind_turn), gust=float(v.gust), tau=v.gust_tau,
                   seed=mission.swarm.seed)


def _count_and_kind(mission: Mission, swarms, dynamics, start) -> tuple[int, str]:
    """How many swarms (the given ones' count) and which dynamics; FleetError if bad."""
    count = _pick(swarms, mission.sim.swarms) if start is None else len(start[0])
    if start is not None and swarms is not None and swarms != count:
        raise FleetError(f"--swarms {swarms}: the initial swarms are {count}; leave it out")
    if count < 1:
        raise FleetError(f"--swarms must be at least 1, got {count}")
    kind = _pick(dynamics, mission.sim.dynamics)
    if kind not in ("free", "unicycle", "both"):
        raise FleetError(f"dynamics {kind!r}: expected free, unicycle or both")
    return count, kind


def _pick(value, default):
    return default if value is None else value


def _heading_and_feed(mission: Mission, heading, feed_forward) -> tuple[str, str]:
    """The unicycles' heading error and feed-forward: the mission's, or the overrides."""
    heading = mission.sim.heading if heading is None else heading
    if heading not in ("wrapped", "augmented"):
        raise FleetError(f"heading {heading!r}: expected wrapped or augmented")
    feed = mission.control.feed_forward if feed_forward is None else feed_forward
    if feed not in ("none", "estimate", "exact"):
        raise FleetError(f"feed-forward {feed!r}: expected none, estimate or exact")
    return heading, feed


def _gradient(mission: Mission, gradient, heading: str, feed: str) -> str:
    """How L_hat is formed: the mission's, or the override; FleetError for an unknown one, or
    one other than "paper" with what needs the analytic omega_d of the paper's L_hat."""
    from fleet.core.seeking import GRADIENTS

    gradient = mission.control.gradient if gradient is None else gradient
    if gradient not in GRADIENTS:
        raise FleetError(f"gradient {gradient!r}: expected one of {', '.join(GRADIENTS)}")
    if gradient != "paper" and (feed == "exact" or heading == "augmented"):
        what = 'feed-forward "exact"' if feed == "exact" else "heading \"augmented\""
        raise FleetError(f'gradient {gradient!r} cannot fly {what}: the analytic omega_d is '
                         'that of the paper\'s L_hat (use feed-forward "estimate")')
    return gradient


def _tolerance(rtol: float) -> float:
    low, high, _ = RANGES["sim", "rtol"]
    if not (math.isfinite(rtol) and low <= rtol <= high):
        raise FleetError(f"--rtol must be within [{low:g}, {high:g}], got {rtol:g}")
    return rtol


def _integrator(mission: Mission, integrator, feed: str) -> str:
    """The continuous law's integrator: the mission's, or the override; FleetError for an
    unknown one, or rk45 asked for a feed-forward (the estimate is a filter ticking every dt;
    the exact omega_d is unbounded where L_hat vanishes, and the steps would shrink to
    nothing there)."""
    method = mission.sim.integrator if integrator is None else integrator
    if method not in ex.INTEGRATORS:
        raise FleetError(f"integrator {method!r}: expected one of {', '.join(ex.INTEGRATORS)}")
    if method == "rk45" and feed != "none":
        why = ("a filter ticking once per fixed step" if feed == "estimate" else
               "unbounded where L_hat vanishes")
        raise FleetError(f'integrator "rk45" cannot fly the feed-forward "{feed}" ({why}): '
                         "use rk4 or auto")
    return method


def _continuous_only(law, heading: str, feed: str, outages) -> None:
    """FleetError when the sampled law `law` meets what only the continuous simulator has."""
    if law is None or not (feed == "exact" or heading != "wrapped" or outages):
        return
    what = ('feed-forward "exact"' if feed == "exact" else "--outage" if outages
            else f"heading {heading!r}")
    raise FleetError(f"{what} needs the continuous simulator: no noise, filter, search nor "
                     "--sampled (the sampled law flies the wrapped heading error, as the "
                     "station does)")


def _sampled_law(mission: Mission, noise_std, heading_noise_deg, filter, search, sampled,
                 gradient: str = "paper", comms=None):
    """The sampled law (fleet.sim.sampled) of `mission` with the overrides, or None when the
    unicycles fly the continuous law (no noise, filter, search nor `sampled`). Its guidance is
    the station's (fleet.mission.layers.guidance_settings); the sampled law flies it at the
    experiment's own speed, gain and turn-rate limit."""
    from fleet.core import robust
    from fleet.core import search as searching
    from fleet.mission.layers import comms_config, guidance_settings
    from fleet.sim.sampled import SampledLaw

    if comms is None:
        comms = comms_config(mission)  # [control] estimation = "consensus"
    comms = comms or None  # False: the central law, whatever the mission says
    sampled = True if comms is not None else sampled

    control, sim = mission.control, mission.sim
    noise = mission.sensor.noise_std if noise_std is None else noise_std
    turn = sim.heading_noise_deg if heading_noise_deg is None else heading_noise_deg
    kind = control.filter if filter is None else filter
    pattern = control.search if search is None else search
    if not (math.isfinite(noise) and noise >= 0):
        raise FleetError(f"--noise-std must be >= 0, got {noise}")
    if not (math.isfinite(turn) and 0 <= turn <= 90):
        raise FleetError(f"--heading-noise must be within [0, 90] degrees, got {turn}")
    if kind not in robust.FILTERS:
        raise FleetError(f"filter {kind!r}: expected one of {', '.join(robust.FILTERS)}")
    if pattern not in searching.MODES:
        raise FleetError(f"search {pattern!r}: expected one of {', '.join(searching.MODES)}")
    on = sim.sampled if sampled is None else sampled
    if not (on or noise > 0 or turn > 0 or kind != "none" or pattern != "none"):
        return None
    guidance = guidance_settings(mission, noise_std=float(noise),
                                 heading_noise=math.radians(turn), filter=kind, search=pattern,
                                 gradient=gradient)
    if comms is not None and (kind != "none" or pattern != "none" or turn > 0
                              or gradient != "paper"):
        raise FleetError("estimation consensus flies each robot's own m_d: it takes no filter, "
                         "search, heading noise or gradient other than 'paper'")
    return SampledLaw(tick=1.0 / control.rate_hz, guidance=guidance, seed=mission.sensor.seed,
                      comms=comms)


def _with_initial(mission: Mission, initial) -> tuple[Mission, tuple, str | None]:
    """(the mission with the initial file's field, if any; (positions, headings); the file)."""
    from fleet.sim.initial import load_initial

    if isinstance(initial, str | Path):
        pos, head, field = load_initial(initial)
        if field is not None:
            # the file's field in place of the mission's whole [field] table (its text, for a
            # flight's run.json, is of no use to an experiment)
            mission = dataclasses.replace(mission, field=field, text="", path=None)
        return mission, (pos, head), str(initial)
    pos, head = (np.asarray(a, dtype=float) for a in initial)
    if pos.ndim != 3 or pos.shape[-1] != 2 or head.shape != pos.shape[:2]:
        raise FleetError(f"initial: expected positions (S, N, 2) and headings (S, N), got "
                         f"{pos.shape} and {head.shape}")
    return mission, (pos, head), None


def simulate(mission: Mission | ex.Experiment | None = None, **overrides) -> SimResult:
    """Run the experiment of `mission` (or a ready Experiment) with `overrides` (see
    `experiment_for`: swarms, dynamics, epsilons, k_gamma, speed, duration, dt, seed,
    outages, rejoin, heading, feed_forward, initial, noise_std, heading_noise_deg, filter,
    search, sampled, integrator, rtol, gradient); writes nothing. The same seeds ([sim] seed for the
    swarms, [sensor] seed for the noise) give the same result."""
    exp = mission if isinstance(mission, ex.Experiment) else experiment_for(mission, **overrides)
    results, summaries, positions, headings = ex.run(exp)
    return SimResult(exp, summaries, results, positions, headings)
