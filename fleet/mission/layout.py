"""Where a live mission's swarm starts: one swarm of vehicles (positions (N, 2) metres ENU and
headings (N,) radians counter-clockwise from East) for the station and the fakes, from the
mission's `[swarm]` section.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fleet.errors import MissionError

LAYOUTS = ("random", "circle", "line", "explicit")


def _headings(headings, count: int, default: np.ndarray) -> np.ndarray:
    if headings is None:
        return default
    out = np.asarray(headings, float)
    if out.ndim == 0:
        out = np.full(count, float(out))
    if out.shape != (count,) or not np.all(np.isfinite(out)):
        raise MissionError(f"headings: expected one finite angle or {count}, got {headings}")
    return np.array(out, float)


def layout(
    count: int,
    kind: str = "random",
    centre: Sequence[float] = (0.0, 0.0),
    radius: float = 20.0,
    seed: int | None = None,
    positions: Sequence[Sequence[float]] | None = None,
    headings: float | Sequence[float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Initial positions (count, 2) metres ENU and headings (count,) radians of one swarm.

    kind:
      "random"   - robots at distances uniform in [radius/4, radius] and uniform angles around
                   `centre` (seeded by `seed`), random headings;
      "circle"   - evenly spaced on a circle of `radius` around `centre`;
      "line"     - evenly spaced along an East-West segment of half-length `radius` through
                   `centre` (exactly collinear: a degenerate geometry, on purpose);
      "explicit" - the given `positions` (count rows of east, north metres).
    Headings are random (seeded by `seed`) unless `headings` (one angle or one per robot,
    radians CCW from East) is given.
    Raises MissionError on an unknown kind or inconsistent arguments.
    """
    if kind not in LAYOUTS:
        raise MissionError(f"layout kind {kind!r}: expected one of {', '.join(LAYOUTS)}")
    if not isinstance(count, int | np.integer) or count < 1:
        raise MissionError(f"layout count must be a positive integer, got {count!r}")
    c = np.asarray(centre, float)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise MissionError(f"layout centre must be two finite numbers (east, north), got {centre}")
    if kind != "explicit" and not (np.isfinite(radius) and radius > 0):
        raise MissionError(f"layout radius must be a positive number of metres, got {radius}")
    if kind != "explicit" and positions is not None:
        raise MissionError(f"layout {kind!r} takes no explicit positions")
    rng = np.random.default_rng(seed)
    default = rng.uniform(-np.pi, np.pi, size=count)  # as the paper's random swarms
    if kind == "random":
        dist = rng.uniform(radius / 4, radius, size=count)
        angle = rng.uniform(0.0, 2 * np.pi, size=count)
        pos = c + dist[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        return pos, _headings(headings, count, default)
    if kind == "circle":
        angle = 2 * np.pi * np.arange(count) / count
        pos = c + radius * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        return pos, _headings(headings, count, default)
    if kind == "line":
        x = np.linspace(-radius, radius, count) if count > 1 else np.zeros(1)
        pos = c + np.stack([x, np.zeros(count)], axis=-1)
        return pos, _headings(headings, count, default)
    if positions is None:
        raise MissionError("layout 'explicit' needs positions (one [east, north] per vehicle)")
    pos = np.asarray(positions, float)
    if pos.shape != (count, 2) or not np.all(np.isfinite(pos)):
        raise MissionError(
            f"explicit positions: expected {count} pairs [east, north] of finite metres, "
            f"got shape {pos.shape}"
        )
    return pos.copy(), _headings(headings, count, default)
