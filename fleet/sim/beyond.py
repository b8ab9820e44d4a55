"""`fleet sim --compare`: the figures beyond the paper, each against its own baseline.

- **Feed-forward vs none** (when the unicycles fly a feed-forward): the same swarms again with
  A = 0. `feedforward.png`: the median (and quartiles) over swarms of the centroid's distance
  to the source against time, and the orbit radii's distributions.
- **Convergence vs noise** (when the unicycles fly the sampled law with reading noise): the
  same swarms at 0, 1/4, 1/2, 1 and 2 times the noise, with the raw L_hat and with the robust
  estimate and the search (fleet.core.robust, fleet.core.search). `noise.png`: the fraction
  that reach the first epsilon, and the median time ratio, against the noise.

Each comparison is also returned as rows for summary.json. The runs use the experiment's
swarms, seeds and durations; only the named setting changes.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from fleet.sim.experiment import Experiment, fly
from fleet.sim.stats import summarize

NOISE_STEPS = (0.0, 0.25, 0.5, 1.0, 2.0)  # times the experiment's reading noise


def _row(exp: Experiment, res, pos: np.ndarray) -> dict:
    s = summarize(res.stats, exp.bound_speeds(pos))  # in wind, its ground speed's bound
    first = s["epsilon"][f"{exp.epsilons[0]:g}"]
    return {"reached": first["reached"], "ratio_median": first.get("ratio_median"),
            "orbit_median": s["orbit_radius"]["median"]}


def compare(exp: Experiment, results: dict, pos: np.ndarray, headings: np.ndarray,
            draw: bool = True) -> tuple[dict, list[Path]]:
    """The comparisons that apply to `exp` (rows by name) and, with `draw`, their figures in
    `exp.out`."""
    rows, paths = {}, []
    own = results.get("unicycle")
    if own is None:
        return rows, paths
    if exp.feed_forward != "none":
        dyn = dataclasses.replace(exp.unicycle(), feed_forward="none")
        base, _ = fly(exp, pos, headings, dyn, exp.law)
        rows["feed_forward"] = {exp.feed_forward: _row(exp, own, pos),
                                "none": _row(exp, base, pos)}
        if draw:
            paths.append(_feedforward_figure(exp, own, base))
    if exp.law is not None and exp.law.guidance.noise_std > 0:
        rows["noise"] = _noise_rows(exp, pos, headings)
        if draw:
            paths.append(_noise_figure(exp, rows["noise"]))
    return rows, paths


def _noise_rows(exp: Experiment, pos, headings) -> list[dict]:
    law, out = exp.law, []
    for step in NOISE_STEPS:
        for name, filt, pattern in (("raw", "none", "none"), ("robust", "kalman", "square")):
            g = dataclasses.replace(law.guidance, noise_std=step * law.guidance.noise_std,
                                    filter=filt, search=pattern)
            res, _ = fly(exp, pos, headings, exp.unicycle(),
                         dataclasses.replace(law, guidance=g))
            out.append({"noise_std": g.noise_std, "law": name, **_row(exp, res, pos)})
    return out


def _feedforward_figure(exp: Experiment, own, base) -> Path:
    import matplotlib.pyplot as plt

    from fleet.sim import plots  # noqa: F401  (selects the Agg backend)

    source = np.asarray(exp.field.source, dtype=float)
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.5))
    for res, label, colour in ((base, "none (A = 0)", "tab:gray"),
                               (own, f"feed-forward {exp.feed_forward}", "tab:blue")):
        d = np.linalg.norm(res.centroids - source, axis=-1)
        q1, med, q3 = np.percentile(d, (25, 50, 75), axis=0)
        left.plot(res.times, med, color=colour, label=label)
        left.fill_between(res.times, q1, q3, color=colour, alpha=0.2)
        right.hist(res.stats.orbit_radius, bins=40, range=(0, 3 * np.median(
            base.stats.orbit_radius)), histtype="step", color=colour,
            label=f"{label}: median {np.median(res.stats.orbit_radius):.2f} m")
    left.set_yscale("log")
    left.set(xlabel="t (s)", ylabel="centroid distance to the source (m)",
             title=f"median and quartiles over {len(own.stats.d0)} swarms")
    right.set(xlabel="orbit radius (m)", ylabel="swarms", title="orbit around the source")
    for ax in (left, right):
        ax.legend(fontsize=8)
    return _save(fig, exp.out / "feedforward.png")


def _noise_figure(exp: Experiment, rows: list[dict]) -> Path:
    import matplotlib.pyplot as plt

    from fleet.sim import plots  # noqa: F401  (selects the Agg backend)

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.5))
    for name, colour in (("raw", "tab:gray"), ("robust", "tab:blue")):
        mine = [r for r in rows if r["law"] == name]
        x = [r["noise_std"] for r in mine]
        left.plot(x, [100 * r["reached"] for r in mine], "o-", color=colour,
                  label="raw L_hat" if name == "raw" else "Kalman L_hat + search")
        right.plot(x, [np.nan if r["ratio_median"] is None else r["ratio_median"]
                       for r in mine], "o-", color=colour)
    left.set(xlabel="reading noise std (field units)",
             ylabel=f"swarms within {exp.epsilons[0]:g} m (%)", ylim=(0, 101),
             title=f"convergence vs noise, {exp.swarms} swarms, {exp.duration:g} s")
    right.set(xlabel="reading noise std (field units)", ylabel="median time ratio",
              title="time to the source over the straight-line bound")
    left.legend(fontsize=8)
    return _save(fig, exp.out / "noise.png")


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
