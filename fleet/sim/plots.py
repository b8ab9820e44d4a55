"""PNG figures of simulations, after the paper's Figures 3-6 (matplotlib, Agg backend).

Every function takes arrays (metres, seconds) and a path, draws one figure, writes it and closes
it. Nothing here integrates anything; see fleet.sim for the arrays' shapes.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _source(ax, source) -> None:
    ax.plot(*source, marker="*", color="k", markersize=12, zorder=5, label="source")


def centroid_figure(
    times: np.ndarray,
    centroids: np.ndarray,
    source: np.ndarray,
    path: Path,
    title: str,
    epsilons: Sequence[float] = (),
) -> Path:
    """Figures 3 and 5: centroid trajectories (top) and distance to the source over time (bottom).

    times (T,) seconds; centroids (S, T, 2) metres; each start is a red point.
    """
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 9), height_ratios=(3, 2))
    for c in centroids:
        top.plot(c[:, 0], c[:, 1], lw=0.8, alpha=0.8)
    top.scatter(centroids[:, 0, 0], centroids[:, 0, 1], color="red", s=12, zorder=4,
                label="initial centroid")
    _source(top, source)
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("east (m)")
    top.set_ylabel("north (m)")
    top.set_title(title)
    top.legend(loc="upper right", fontsize=8)
    dist = np.linalg.norm(centroids - np.asarray(source), axis=-1)
    for d in dist:
        bottom.plot(times, d, lw=0.8, alpha=0.8)
    for e in epsilons:
        bottom.axhline(e, color="k", ls="--", lw=0.8)
    bottom.set_xlabel("time (s)")
    bottom.set_ylabel("centroid distance to source (m)")
    bottom.set_ylim(bottom=0)
    bottom.grid(alpha=0.3)
    return _save(fig, path)


def robots_figure(
    panels: Sequence[tuple[str, np.ndarray]],
    source: np.ndarray,
    path: Path,
    suptitle: str = "",
) -> Path:
    """Figures 4 and 6: one panel per (title, positions (T, N, 2) metres) of a single swarm.

    Robot trajectories in grey with their start (yellow) and end (blue) points, the centroid
    track in red with its start as a red point, and the initial and final geometry outlined.
    """
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 5 * len(panels)), squeeze=False)
    for ax, (title, p) in zip(axes[:, 0], panels, strict=True):
        c = p.mean(axis=1)
        for i in range(p.shape[1]):
            ax.plot(p[:, i, 0], p[:, i, 1], color="0.6", lw=0.7)
        ax.plot(c[:, 0], c[:, 1], color="red", lw=1.2, label="centroid")
        ax.scatter(*c[0], color="red", s=30, zorder=5)
        for k, colour, label in ((0, "gold", "start"), (-1, "tab:blue", "end")):
            ring = np.vstack([p[k], p[k][:1]])
            ax.plot(ring[:, 0], ring[:, 1], color=colour, lw=0.8)
            ax.scatter(p[k, :, 0], p[k, :, 1], color=colour, edgecolor="k", s=25, zorder=6,
                       label=f"robots at {label}")
        _source(ax, source)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(title)
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
        ax.legend(loc="best", fontsize=8)
    if suptitle:
        fig.suptitle(suptitle)
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    path = Path(path)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
