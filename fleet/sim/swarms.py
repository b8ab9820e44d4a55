"""Swarm initial conditions: the paper's random swarms, nearly degenerate ones, and layouts.

Section 4 of the paper: formation centres drawn from a normal distribution, five robots placed
around each at random distances and random angles, random initial headings. `random_swarms`
and `degenerate_swarms` return batches for the simulator (arrays (S, N, 2) and (S, N)); one
swarm of vehicles for a live mission is placed by `fleet.mission.layout`.

Positions are metres in the local ENU frame; headings are radians counter-clockwise from East
(the paper's alpha), in [-pi, pi).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fleet.errors import MissionError


def _rng(seed: int | np.random.Generator | None) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def random_headings(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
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
    return positions, random_headings(rng, (count, robots))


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
    return centres[:, None, :] + offsets, random_headings(rng, (count, robots))
