"""The paper's Figures 3-6 for one `fleet sim` experiment, as PNG files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fleet.sim import dynamics as sim
from fleet.sim import plots, swarms
from fleet.sim.experiment import Experiment


def figures(exp: Experiment, results: dict, pos: np.ndarray, headings: np.ndarray) -> list[Path]:
    """Figures 3 (free dynamics) and 5 (unicycles) of `results`, 4 (nearly degenerate swarms)
    and 6 (one swarm under a low and a high gain) into `exp.out`; returns their paths.
    pos (S, N, 2) metres and headings (S, N) radians are the experiment's initial swarms."""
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
    free = sim.FreeDynamics(gradient=exp.gradient)
    for dyn, res in results.items():
        if dyn not in names:  # the drop-out row: in the table, not the centroid figures
            continue
        file, title = names[dyn]
        if dyn == "free" and free_horizon > exp.duration:
            res = sim.simulate(exp.field, pos[res.record], free, free_horizon,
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
        res = sim.simulate(exp.field, p, free, free_horizon, dt=free_dt,
                           epsilons=exp.epsilons, record=[0], record_every=free_horizon / 500)
        panels.append((f"nearly degenerate ({label}), free dynamics, {free_horizon:g} s",
                       res.positions[0]))
    out.append(plots.robots_figure(panels, source, exp.out / "fig4-degenerate.png"))
    # Figure 6 shows the swarm whose start is most typical: d0 nearest the median.
    d0 = np.linalg.norm(pos.mean(axis=1) - source, axis=-1)
    pick = int(np.argmin(np.abs(d0 - np.median(d0))))
    panels = []
    for k in exp.k_gamma_compare:
        dyn = exp.unicycle(k)
        horizon = min(exp.duration, 120.0)
        res = sim.simulate(exp.field, pos[pick:pick + 1], dyn, horizon, headings[pick:pick + 1],
                           dt=min(exp.dt, 0.2 / k),
                           epsilons=exp.epsilons, record=[0], record_every=0.1)
        panels.append((f"k_gamma = {k:g}: deformation {res.stats.deformation[0]:.2f} m "
                       f"(bound {dyn.deformation_bound:.2f} m)", res.positions[0]))
    out.append(plots.robots_figure(panels, source, exp.out / "fig6-gain.png",
                                   "one swarm under a low and a high k_gamma"))
    return out
