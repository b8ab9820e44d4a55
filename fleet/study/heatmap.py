"""The sweep's figure: success rate and median time ratio over two of its axes, as heat maps
(every other axis and the seeds pooled, as in fleet.study.results.pooled)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fleet.study.plan import Sweep
from fleet.study.results import pooled, scalar


def grid(sweep: Sweep, results: dict[str, dict]) -> tuple[list, list, np.ndarray, np.ndarray]:
    """(x values, y values, success (Y, X), ratio (Y, X)) of the heat-map axes; NaN where no
    cell finished."""
    ax, ay = sweep.heatmap
    xs = list(dict.fromkeys(c.values[ax] for c in sweep.cells))
    ys = list(dict.fromkeys(c.values[ay] for c in sweep.cells))
    success = np.full((len(ys), len(xs)), np.nan)
    ratio = np.full_like(success, np.nan)
    groups = pooled(sweep, results, sweep.heatmap)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            g = groups.get((scalar(x), scalar(y)))
            if g is not None:
                success[i, j] = np.nan if g["success"] is None else g["success"]
                ratio[i, j] = np.nan if g["ratio"] is None else g["ratio"]
    return xs, ys, success, ratio


def draw(sweep: Sweep, results: dict[str, dict], path: Path) -> Path:
    """Write the two heat maps side by side to `path` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs, ys, success, ratio = grid(sweep, results)
    what = "converged" if sweep.mode == "live" else "reached epsilon"
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
    panels = ((success, f"fraction {what}", "viridis", "{:.0%}", (0.0, 1.0)),
              (ratio, "median time ratio to the straight-line bound", "magma_r", "{:.2f}",
               (None, None)))
    for ax, (data, title, cmap, fmt, (lo, hi)) in zip(axes, panels, strict=True):
        image = ax.imshow(np.ma.masked_invalid(data), cmap=cmap, origin="lower", aspect="auto",
                          vmin=lo, vmax=hi)
        fig.colorbar(image, ax=ax, shrink=0.85)
        for i in range(len(ys)):
            for j in range(len(xs)):
                if np.isfinite(data[i, j]):
                    r, g, b, _ = image.cmap(image.norm(data[i, j]))
                    light = 0.299 * r + 0.587 * g + 0.114 * b > 0.5
                    ax.text(j, i, fmt.format(data[i, j]), ha="center", va="center",
                            fontsize=8, color="black" if light else "white")
        ax.set_xticks(range(len(xs)), [str(x) for x in xs])
        ax.set_yticks(range(len(ys)), [str(y) for y in ys])
        ax.set_xlabel(sweep.heatmap[0])
        ax.set_ylabel(sweep.heatmap[1])
        ax.set_title(title, fontsize=10)
    fig.suptitle(f"sweep {sweep.name} ({sweep.mode}, {len(sweep.cells)} cells)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
