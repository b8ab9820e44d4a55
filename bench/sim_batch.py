"""Vectorised RK4 against per-swarm solve_ivp on the paper's 1000 unicycle swarms, in one run.

Both integrate the same right-hand side (fleet.sim) from the same seeds: RK4 for all swarms at
once at the mission's step, solve_ivp (RK45) one swarm at a time at scipy's default tolerances,
as the paper did. Accuracy is judged against a tight solve_ivp (rtol 1e-10) on a subset.
Prints the medians of the times to epsilon, the speed ratio and the largest differences.

Then the wrapped heading error (fleet sim's default), whose right-hand side jumps at +-pi: the
vectorised adaptive Dormand-Prince (fleet.sim.adaptive, rtol 1e-9, `fleet sim`'s default)
and RK4 at the mission's step, timed on all swarms, and the share of the reference swarms
whose times to both epsilons agree with a tight solve_ivp within 0.01 s.

    python bench/sim_batch.py [--swarms 1000] [--subset 100] [--reference 30]

solve_ivp over all 1000 swarms takes minutes; with --subset K it runs K swarms and scales its
time per swarm to the whole batch (and says so).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from fleet.mission.check import load_mission
from fleet.sim import dynamics as sim
from fleet.sim import swarms
from fleet.sim.adaptive import simulate_adaptive

MISSION = Path(__file__).resolve().parent.parent / "missions" / "paper-sim.toml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--swarms", type=int, default=1000)
    parser.add_argument("--subset", type=int, default=None,
                        help="solve_ivp on this many swarms only, time scaled per swarm")
    parser.add_argument("--reference", type=int, default=30,
                        help="swarms integrated with rtol 1e-10 to measure both errors")
    args = parser.parse_args()

    m = load_mission(MISSION)
    field, s = m.field_model, m.sim
    duration, eps = m.run.duration, s.epsilons
    # the augmented form (eq. 9): smooth, so RK4 keeps its order and the tight reference is
    # a true one; the wrapped default jumps at delta = +-pi (fleet.sim.dynamics)
    dyn = sim.UnicycleDynamics(m.control.speed, m.control.k_gamma, heading="augmented")
    pos, head = swarms.random_swarms(args.swarms, s.robots, centroid_std=s.centroid_std,
                                     radius=s.radius, seed=s.seed)
    print(f"{args.swarms} paper swarms, {duration:g} s, epsilons {list(eps)}, RK4 dt {s.dt:g} s")

    t0 = time.perf_counter()
    rk4 = sim.simulate(field, pos, dyn, duration, head, dt=s.dt, epsilons=eps).stats
    t_rk4 = time.perf_counter() - t0

    k = args.swarms if args.subset is None else min(args.subset, args.swarms)
    t0 = time.perf_counter()
    ivp = np.vstack([
        sim.simulate_reference(field, pos[i], dyn, duration, head[i], epsilons=eps).first_time
        for i in range(k)
    ])
    t_ivp = (time.perf_counter() - t0) * args.swarms / k
    scaled = "" if k == args.swarms else f" (measured on {k} swarms, scaled per swarm)"

    r = min(args.reference, args.swarms)
    ref = np.vstack([
        sim.simulate_reference(field, pos[i], dyn, duration, head[i], epsilons=eps,
                               rtol=1e-10, atol=1e-10).first_time
        for i in range(r)
    ])

    def err(a, b):
        both = np.isfinite(a) & np.isfinite(b)
        d = np.abs(a - b)[both]
        mismatch = int(np.sum(np.isfinite(a) != np.isfinite(b)))
        return (np.max(d) if d.size else 0.0), (np.median(d) if d.size else 0.0), mismatch

    print(f"RK4 (vectorised)   {t_rk4:8.1f} s")
    print(f"solve_ivp per swarm {t_ivp:7.1f} s{scaled}")
    print(f"speed-up           {t_ivp / t_rk4:8.1f} x")
    for j, e in enumerate(eps):
        med = np.nanmedian(rk4.first_time[:k, j])
        print(f"epsilon {e:g} m, same {k} swarms: median time to epsilon RK4 {med:.4f} s,"
              f" solve_ivp {np.nanmedian(ivp[:, j]):.4f} s")
    mx, md, mm = err(rk4.first_time[:k], ivp)
    print(f"RK4 vs solve_ivp ({k} swarms): largest difference {mx:.3g} s, median {md:.3g} s,"
          f" reached by one only: {mm}")
    for name, times in (("RK4", rk4.first_time[:r]), ("solve_ivp default", ivp[:r])):
        mx, md, mm = err(times, ref)
        print(f"{name:<17} vs tight reference ({r} swarms): largest error {mx:.3g} s,"
              f" median {md:.3g} s, reached by one only: {mm}")
    wrapped(field, pos, head, duration, eps, s.dt, r, m)


def wrapped(field, pos, head, duration, eps, dt, r, m) -> None:
    """The wrapped heading error: adaptive rk45 and RK4 timed, and against a tight solve_ivp."""
    dyn = sim.UnicycleDynamics(m.control.speed, m.control.k_gamma)
    t0 = time.perf_counter()
    rk4 = sim.simulate(field, pos, dyn, duration, head, dt=dt, epsilons=eps).stats.first_time
    t_rk4 = time.perf_counter() - t0
    t0 = time.perf_counter()
    rk45 = simulate_adaptive(field, pos, dyn, duration, head, rtol=m.sim.rtol, atol=m.sim.rtol,
                             epsilons=eps).stats.first_time
    t_rk45 = time.perf_counter() - t0
    ref = np.vstack([
        sim.simulate_reference(field, pos[i], dyn, duration, head[i], epsilons=eps,
                               rtol=1e-10, atol=1e-10).first_time
        for i in range(r)
    ])

    def agree(a):
        same = (np.abs(a - ref) <= 0.01) | (np.isnan(a) & np.isnan(ref))
        return int(np.sum(np.all(same, axis=1)))

    print(f"wrapped delta, {len(pos)} swarms: RK4 at {dt:g} s {t_rk4:.1f} s (baseline), "
          f"rk45 at rtol {m.sim.rtol:g} {t_rk45:.1f} s ({t_rk45 / t_rk4:.2f} x)")
    print(f"wrapped delta vs tight solve_ivp ({r} swarms, both epsilons within 0.01 s): "
          f"rk45 {agree(rk45[:r])}/{r}, RK4 {agree(rk4[:r])}/{r}")


if __name__ == "__main__":
    main()
