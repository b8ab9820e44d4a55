"""The sampled law (fleet.sim.sampled) against the continuous RK4, on the paper's swarms.

The same 1000 unicycle swarms (missions/paper-sim.toml, 300 s) through: the continuous law
with RK4 at the mission's step (the baseline), the sampled law at 10 Hz without noise, and
with 5 % reading noise under the raw law and under the Kalman L_hat with the search. Each runs
`--repeat` times in this process, alternating; prints the median wall time of each, its ratio
to the baseline, and the swarm-steps per second.

    python bench/sampled_law.py [--swarms 1000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from fleet.core.fields import length_scale
from fleet.core.guidance import GuidanceConfig
from fleet.mission.check import load_mission
from fleet.sim import dynamics as sim
from fleet.sim import swarms
from fleet.sim.sampled import SampledLaw, simulate_sampled

MISSION = Path(__file__).resolve().parent.parent / "missions" / "paper-sim.toml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--swarms", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    m = load_mission(MISSION)
    field, s, duration = m.field_model, m.sim, m.run.duration
    dyn = sim.UnicycleDynamics(m.control.speed, m.control.k_gamma)
    pos, head = swarms.random_swarms(args.swarms, s.robots, centroid_std=s.centroid_std,
                                     radius=s.radius, seed=s.seed)
    tick = 1.0 / m.control.rate_hz

    def law(**kw) -> SampledLaw:
        return SampledLaw(tick, GuidanceConfig(hessian=field.hessian_bound,
                                               scale=length_scale(field), **kw))

    runs = {
        f"continuous RK4, dt {s.dt:g} s": (
            lambda: sim.simulate(field, pos, dyn, duration, head, dt=s.dt), s.dt),
        "sampled 10 Hz, no noise": (
            lambda: simulate_sampled(field, pos, head, dyn, law(), duration), tick),
        "sampled, 5 % noise, raw": (
            lambda: simulate_sampled(field, pos, head, dyn, law(noise_std=0.05), duration),
            tick),
        "sampled, 5 % noise, Kalman + search": (
            lambda: simulate_sampled(field, pos, head, dyn, law(
                noise_std=0.05, filter="kalman", search="square"), duration), tick),
    }
    times = {name: [] for name in runs}
    for _ in range(args.repeat):
        for name, (fn, _) in runs.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    base = float(np.median(next(iter(times.values()))))
    print(f"{args.swarms} paper swarms, {duration:g} s, median of {args.repeat} runs each")
    for name, (_, step) in runs.items():
        med = float(np.median(times[name]))
        rate = args.swarms * duration / step / med
        print(f"  {name:<38} {med:7.2f} s  x{med / base:5.2f} of the baseline  "
              f"{rate / 1e6:6.2f} M swarm-steps/s")


if __name__ == "__main__":
    main()
