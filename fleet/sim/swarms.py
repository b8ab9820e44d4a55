"""Swarm initial conditions: the paper's random swarms, nearly degenerate ones, and layouts.

Section 4 of the paper: formation centres drawn from a normal distribution, five robots placed
around each at random distances and random angles, random initial headings. `random_swarms`
and `degenerate_swarms` return batches for the simulator (arrays (S, N, 2) and (S, N));
`layout` places one swarm of vehicles (arrays (N, 2) and (N,)) for the station and the fakes.

Positions are metres in the local ENU frame; headings are radians counter-clockwise from East
(the paper's alpha), in [-pi, pi).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fleet.errors import MissionError

LAYOUTS = ("random", "circle", "line", "explicit")


def _rng(seed: int | np.random.Generator | None) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def _random_headings(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    return rng.uniform(-np.pi, np.pi, size=shape)


def random_swarms(
    count: int,
    robots: int = 5,
    centroid_mean: Sequence[float] = (0.0, 0.0),
    centroid_std: float = 10.0,
    radius: tuple[float, float] = (0.5, 3.0),
    seed: int | np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """`count` random swarms of `robots` robots each, as in the paper's section 4.

    Centroids are normal with mean `centroid_mean` and standard deviation `centroid_std`
    (metres, per axis). Each robot sits at a distance uniform in `radius` = (min, max) metres
    and an angle uniform in [0, 2 pi) around its centre; the swarm is then shifted so that its
    centroid is exactly the drawn centre (the paper's red point). Headings are uniform.

    Returns positions (count, robots, 2) metres and headings (count, robots) radians.
    """
    if count < 1 or robots < 1:
        raise MissionError(f"need at least one swarm of one robot, got {count} x {robots}")
    rmin, rmax = radius
    if not 0 <= rmin <= rmax or rmax <= 0:
        raise MissionError(f"swarm radius range must satisfy 0 <= min <= max, max > 0: {radius}")
    rng = _rng(seed)
    centres = np.asarray(centroid_mean, float) + centroid_std * rng.standard_normal((count, 2))
    dist = rng.uniform(rmin, rmax, size=(count, robots))
    angle = rng.uniform(0.0, 2 * np.pi, size=(count, robots))
    offsets = dist[..., None] * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    offsets -= offsets.mean(axis=-2, keepdims=True)
    positions = centres[:, None, :] + offsets
    return positions, _random_headings(rng, (count, robots))


def degenerate_swarms(
    count: int,
    robots: int = 5,
    centroid_mean: Sequence[float] = (0.0, 0.0),
    centroid_std: float = 10.0,
    length: float = 4.0,
    thickness: float = 0.05,
    direction: float = 0.0,
    seed: int | np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """`count` nearly collinear swarms (the paper's Figure 4).

    Robots lie at uniform positions along a segment of `length` metres through the centroid,
    at angle `direction` radians from East (0: horizontal, pi/2: vertical), displaced across it
    by normal noise of standard deviation `thickness` metres. Centroids and headings as in
    `random_swarms`. Returns positions (count, robots, 2) and headings (count, robots).
    """
    if count < 1 or robots < 1:
        raise MissionError(f"need at least one swarm of one robot, got {count} x {robots}")
    rng = _rng(seed)
    centres = np.asarray(centroid_mean, float) + centroid_std * rng.standard_normal((count, 2))
    along = rng.uniform(-length / 2, length / 2, size=(count, robots))
    across = thickness * rng.standard_normal((count, robots))
    axis = np.array([np.cos(direction), np.sin(direction)])
    normal = np.array([-axis[1], axis[0]])
    offsets = along[..., None] * axis + across[..., None] * normal
    offsets -= offsets.mean(axis=-2, keepdims=True)
    return centres[:, None, :] + offsets, _random_headings(rng, (count, robots))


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
    default = _random_headings(rng, (count,))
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
