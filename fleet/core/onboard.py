"""Each aircraft's own guiding direction, as it would estimate it onboard (fleet.core.consensus).

Under [control] estimation = "consensus" the station holds, for every aircraft in the sums, the
estimates that aircraft would hold onboard: fed only by the aircraft its comms graph lets it
hear (rebuilt every tick from the positions the tick flies on), R rounds of consensus a tick,
and each aircraft then turns toward its own m_d^i. The station, replay's recompute and the
tests run this one class, so with the same ticks they give the same turns: the lost messages
are drawn from one generator seeded by the mission, and the estimates are warm-started only
while the same aircraft fly in the same order (another set begins every estimate afresh from
its own inputs, as the estimator does when who flies changes). Each aircraft keeps the last m_d^i
it had through such a new beginning (and one lost, when it is back), as it would onboard, until
its estimates point again: one cut off from the others has none of its own, and would otherwise
fly straight on for good.

The central m_d (every reading at one place, the paper's) is still formed by the controller,
for comparison only: `worst_angle` is the largest angle between any m_d^i and it. A graph in
parts makes each part seek on its own; `parts` counts them. Pure numpy, no I/O.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fleet.angles import wrap_pi
from fleet.core.consensus import CommsConfig, ConsensusEstimator, graph


class OwnStep(NamedTuple):
    """One tick of the aircraft's own estimates.

    m_d: (N, 2) each aircraft's unit m_d^i (NaN while it has none yet). delta: (N,) rad, its
    heading error against its own m_d^i (0 while it has none: it flies straight on).
    edges: (E, 2) indices into the tick's aircraft of the pairs that hear each other.
    parts: how many connected parts the graph has. worst_angle: rad, the largest angle of any
    m_d^i to the central m_d (NaN without a valid central m_d or any m_d^i).
    """

    m_d: np.ndarray
    delta: np.ndarray
    edges: np.ndarray
    parts: int
    worst_angle: float


class OwnDirections:
    """The onboard estimates of one swarm under `config`, lost messages drawn from `seed`."""

    def __init__(self, config: CommsConfig, seed: int = 0) -> None:
        self.config = config
        self.rng = np.random.default_rng(seed)
        self._estimator = ConsensusEstimator(config, self.rng)
        self._ids: np.ndarray | None = None
        self._held: dict[int, np.ndarray] = {}  # fleet id -> its last m_d^i before a reset
        self._fill = False  # the first step after a reset gives each its held m_d^i

    def reset(self) -> None:
        """Forget the estimates: the next step begins every one afresh (same generator); each
        aircraft's last m_d^i is kept, for it to hold until its estimates point again."""
        m_d = self._estimator.m_d
        if self._ids is not None and m_d is not None:
            self._held.update((int(i), d) for i, d in zip(self._ids, m_d[0], strict=True)
                              if np.isfinite(d[0]))
        self._estimator = ConsensusEstimator(self.config, self.rng)
        self._ids = None
        self._fill = bool(self._held)

    def step(self, ids: np.ndarray, positions: np.ndarray, headings: np.ndarray,
             values: np.ndarray, central: np.ndarray | None) -> OwnStep:
        """The tick of the aircraft `ids` (N,) at `positions` (N, 2) m with `headings` (N,) rad
        (CCW from East) and readings `values` (N,); `central` (2,) the central m_d to compare
        with, or None when it is not valid."""
        ids = np.asarray(ids)
        if self._ids is None or not np.array_equal(ids, self._ids):
            self.reset()
            self._ids = ids.copy()
        n = len(ids)
        active = np.ones((1, n), dtype=bool)
        pos = np.asarray(positions, dtype=float).reshape(1, n, 2)
        heard = graph(pos, active, self.config)
        own = self._estimator.tick(pos, np.asarray(values, dtype=float).reshape(1, n), active,
                                   heard)[0]
        if self._fill:
            self._hold(ids, own)
            self._fill = False
        delta = np.nan_to_num(wrap_pi(np.asarray(headings, dtype=float)
                                      - np.arctan2(own[:, 1], own[:, 0])))
        edges = self._estimator.pairs  # found by the tick on the edge list, else here
        if edges is None:
            edges = np.stack(np.nonzero(np.triu(heard[0], 1)), axis=1)
        worst = math.nan
        pointing = np.isfinite(own[:, 0])
        if central is not None and pointing.any():
            cos = np.clip(own[pointing] @ np.asarray(central, dtype=float), -1.0, 1.0)
            worst = float(np.arccos(cos).max())
        return OwnStep(m_d=own, delta=delta, edges=edges,
                       parts=int(np.unique(self._estimator.labels[0]).size), worst_angle=worst)

    def _hold(self, ids: np.ndarray, own: np.ndarray) -> None:
        """Give each aircraft without an m_d^i yet the last it held (in `own`, the estimator's
        own array, so later ticks keep it). One lost and back holds the one it had when lost,
        as it would onboard: it flew on toward it meanwhile."""
        for k, i in enumerate(ids.tolist()):
            held = self._held.get(i)
            if held is not None and not np.isfinite(own[k, 0]):
                own[k] = held


class OnboardStats:
    """How far the aircraft's own m_d^i were from the central m_d over a run (after the first
    `settle` s, while the estimates find the averages), and how often the graph was in parts."""

    def __init__(self, settle: float = 1.0) -> None:
        self.settle = settle
        self.angles: list[float] = []  # rad, each tick's worst angle after settle
        self.ticks = 0
        self.split = 0  # ticks the comms graph was in parts

    def add(self, t: float, worst_angle: float, parts: int) -> None:
        """One tick at mission time `t` s: its worst angle (rad) and the graph's parts."""
        self.ticks += 1
        self.split += parts > 1
        if t >= self.settle and math.isfinite(worst_angle):
            self.angles.append(worst_angle)

    def as_dict(self) -> dict:
        """{"ticks", "split_fraction", "worst_angle_deg": {"median", "p95", "max"}} ({} without
        a tick)."""
        if not self.ticks:
            return {}
        a = np.degrees(np.asarray(self.angles)) if self.angles else np.full(1, np.nan)
        return {"ticks": self.ticks, "split_fraction": self.split / self.ticks,
                "worst_angle_deg": {"median": float(np.median(a)),
                                    "p95": float(np.percentile(a, 95)), "max": float(a.max())}}
