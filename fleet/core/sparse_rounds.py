"""Consensus rounds on a sparse graph: one swarm of many robots (fleet.core.consensus).

The estimator's dense rounds cost N^2 a round whoever hears whom: at a thousand aircraft and 20
rounds a tick, over 100 ms a tick. A comms range or the k nearest leave each robot a few dozen
neighbours, so one swarm of SPARSE_FROM robots or more runs the same rounds on its edge list:
the graph from a k-d tree, average consensus as a sparse matrix product with the same
Metropolis (or constant) weights, max consensus as a maximum over each robot's row, the parts
as connected components. The same rule, to rounding: lost messages are drawn per edge rather
than per pair of slots, so a run is repeatable on either path, and a swarm is always on the
same one (it depends on N only). Pure numpy and scipy, no I/O.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

SPARSE_FROM = 128  # robots in one swarm from which its rounds run on the edge list


def near_graph(positions: np.ndarray, active: np.ndarray, model: str, radius: float,
               k: int) -> np.ndarray:
    """(N, N) bool, who hears whom among the `active` (N,) robots at `positions` (N, 2) m:
    within `radius` m ("range") or each robot's `k` nearest, either way round ("knn")."""
    n = len(active)
    idx = np.flatnonzero(active)
    heard = np.zeros((n, n), dtype=bool)
    if len(idx) < 2:
        return heard
    tree = cKDTree(positions[idx])
    if model == "range":
        pairs = tree.query_pairs(radius, output_type="ndarray")
        i, j = idx[pairs[:, 0]], idx[pairs[:, 1]]
    else:
        kk = min(k, len(idx) - 1)
        _, near = tree.query(positions[idx], k=kk + 1)
        i = np.repeat(idx, kk)
        j = idx[near[:, 1:].reshape(-1)]  # the first is the robot itself
    heard[i, j] = True
    heard[j, i] = True
    heard[idx, idx] = False
    return heard


class SparseRounds:
    """The rounds of one tick on the graph `adjacency` (N, N) bool (symmetric, no self-loops):
    consensus step `step` (0: Metropolis), each message lost with chance `loss`, drawn by
    `rng`."""

    def __init__(self, adjacency: np.ndarray, step: float, loss: float,
                 rng: np.random.Generator) -> None:
        n = adjacency.shape[0]
        self.n, self.loss, self.rng = n, loss, rng
        iu, ju = np.nonzero(np.triu(adjacency, 1))  # each pair once: its index, its id
        self.pair_list = np.stack([iu, ju], axis=1)  # (E, 2), i < j
        ids = np.arange(len(iu))
        both = coo_matrix((np.concatenate([ids, ids]) + 1, (np.concatenate([iu, ju]),
                                                          np.concatenate([ju, iu]))),
                          shape=(n, n)).tocsr()  # by row; ids + 1, as a 0 would be dropped
        self.cols, self.indptr = both.indices, both.indptr
        self.edge = both.data - 1  # each entry's pair
        deg = np.diff(self.indptr)
        self.rows = np.repeat(np.arange(n), deg)
        self.w = (np.full(len(self.rows), step) if step > 0 else
                  1.0 / (1.0 + np.maximum(deg[self.rows], deg[self.cols])))
        self.empty = deg == 0
        self._matrix = csr_matrix((self.w, self.cols, self.indptr), shape=(n, n))
        self._rowsum = np.bincount(self.rows, weights=self.w, minlength=n)
        self._heard = np.full(len(self.rows) + 1, -np.inf)  # a row's neighbours' values, and
        # one -inf past the end for reduceat

    def _kept(self) -> np.ndarray | None:
        """Which entries carry their message this round (both ways of a pair alike)."""
        if self.loss <= 0:
            return None
        return (self.rng.random(len(self.pair_list)) >= self.loss)[self.edge]

    def mix(self, values: np.ndarray) -> np.ndarray:
        """One round of average consensus over (N, K) `values`."""
        kept = self._kept()
        matrix, rowsum = self._matrix, self._rowsum
        if kept is not None:
            w = self.w * kept
            matrix = csr_matrix((w, self.cols, self.indptr), shape=(self.n, self.n))
            rowsum = np.bincount(self.rows, weights=w, minlength=self.n)
        return values + matrix @ values - rowsum[:, None] * values

    def max(self, values: np.ndarray) -> np.ndarray:
        """One round of max consensus over (N,) `values`."""
        heard = self._heard
        np.take(values, self.cols, out=heard[:-1])
        kept = self._kept()
        if kept is not None:
            heard[:-1][~kept] = -np.inf
        best = np.maximum.reduceat(heard, self.indptr[:-1])
        best[self.empty] = -np.inf
        return np.maximum(values, best)

    def roots(self, active: np.ndarray) -> np.ndarray:
        """(N,) the smallest index in each active robot's part (N for inactive ones)."""
        _, label = connected_components(self._matrix, directed=False)
        root = np.full(label.max() + 1, self.n)
        np.minimum.at(root, label, np.arange(self.n))
        return np.where(active, root[label], self.n)
