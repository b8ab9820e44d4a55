"""Fully distributed estimation of the guiding direction: each robot its own m_d, by consensus.

The paper forms L_hat = 1/(N D^2) sum_i sigma_i (r_i - r_c) at one place, from every robot's
reading and position. Bautista, Acuaviva, Hinojosa, Yao, Jimenez and Garcia de Marina ("Fully
distributed and resilient source seeking for robot swarms", arXiv 2410.15921) drop that centre:
each robot estimates the centroid and the ascending direction from its neighbours only, at a
higher rate than it steers, and tracks its own estimate. Here, vectorised over swarms:

Each robot i holds, per control tick k, estimates of three averages over the swarm,

    c_i  ~ 1/N sum_j r_j                      (the centroid)
    s_i  ~ 1/N sum_j sigma_j                   (the mean reading)
    x_i  ~ 1/N sum_j x_j,  p_i ~ 1/N sum_j sigma_j x_j,   x_j = r_j - c_j (its own offset)

by average consensus: R rounds a tick of e_i <- e_i + sum_j w_ij (e_j - e_i) over the robots j it
hears, with Metropolis weights w_ij = 1 / (1 + max(deg_i, deg_j)) (each robot needs only its
neighbours' degrees; symmetric and doubly stochastic, so the swarm's average is kept and, on a
connected graph, every estimate tends to it), or a constant step `step`. Warm-started (the
dynamic average consensus of Zhu and Martinez), each tick begins from the last tick's estimates
moved by the change of the robot's own inputs, e_i <- e_i + z_i(k) - z_i(k-1), so the averages
are tracked rather than found afresh; a change of who flies starts every estimate afresh from
its own input. A robot's offset x_i is taken from its newest centroid estimate after every round,
its averages moved by the change, so the sums stay the inputs' sums within a tick too.
D^2 = max_j |x_j|^2 comes from the same rounds of max consensus, begun afresh each tick. Each
robot's estimate of eq. 4 is then

    L_i = (p_i - s_i x_i) / D_i^2,

the readings' covariance with the offsets, the same as 1/(N D^2) sum_j (sigma_j - mean) x_j, the
centred form of eq. 4 the central law uses, once the estimates agree. m_d^i = L_i / |L_i|, or the
robot's previous m_d^i where |L_i| is too small to point anywhere, or where the robot's part has
fewer than MIN_PART robots: one or two cannot tell a gradient (the central law needs three), and
alone a robot's offset and covariance are rounding, whose ratio points anywhere.

Warm starts keep, in every part of the graph, the sum of the estimates minus the sum of the
inputs: zero from a cold start, and rounds within a part do not change it. But while two parts
are joined their estimates tend to the joined average, so at a split each part would keep a
share of the other's sum and believe in the whole swarm's centroid for good. So a robot whose
part gained or lost members (who is in it, from the graph of this tick) begins afresh from its
own inputs, and with it every robot of its new part, which all changed too: every part's sums
are then its own. Onboard a robot learns who is in its part by flooding its members' ids over
the same rounds (a part no wider than the rounds); here it is taken from the tick's graph.

A message between two robots is lost with probability `loss` in each round, both ways together
(an exchange that fails is skipped by both, so the average is still kept). Who hears whom is
`graph`'s: everyone, everyone within `range` metres, or each robot's k nearest (either way
round). On a graph in parts each part's estimates tend to that part's own averages: each part
seeks on its own (`parts` counts them). Pure numpy, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fleet.core.sparse_rounds import SPARSE_FROM, SparseRounds, near_graph

MODELS = ("all", "range", "knn")
ZERO_L = 1e-12  # |L_i| below this points nowhere: the previous m_d^i is kept
MIN_PART = 3  # robots a part needs to point: smaller parts keep their previous m_d^i


@dataclass(frozen=True)
class CommsConfig:
    """Who hears whom and how the consensus runs.

    model: "all", "range" (within `range` metres) or "knn" (the `k` nearest, either way round).
    rounds: consensus rounds per control tick. loss: the chance a message between two robots is
    lost in a round. step: a constant consensus step (0: Metropolis weights). warm: start each
    tick from the last tick's estimates.
    """

    model: str = "all"
    range: float = float("inf")
    k: int = 6
    rounds: int = 20
    loss: float = 0.0
    step: float = 0.0
    warm: bool = True

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"comms model {self.model!r}: expected one of {', '.join(MODELS)}")
        if not self.range > 0:
            raise ValueError(f"comms range {self.range!r}: expected metres > 0")
        if self.k < 1 or self.rounds < 1:
            raise ValueError(f"comms k {self.k} and rounds {self.rounds}: expected >= 1")
        if not 0.0 <= self.loss < 1.0:
            raise ValueError(f"comms loss {self.loss!r}: expected a probability in [0, 1)")
        if not 0.0 <= self.step < 1.0:
            raise ValueError(f"comms step {self.step!r}: expected 0 (Metropolis) or in (0, 1)")


def graph(positions: np.ndarray, active: np.ndarray, config: CommsConfig) -> np.ndarray:
    """(S, N, N) bool, who hears whom among the `active` (S, N) robots at `positions`
    (S, N, 2) m: symmetric, no self-loops, inactive robots hear and are heard by no one."""
    s, n = active.shape
    if s == 1 and n >= SPARSE_FROM and config.model != "all":  # a k-d tree, not N^2 distances
        return near_graph(positions[0], active[0], config.model, config.range, config.k)[None]
    pair = active[:, :, None] & active[:, None, :]
    pair &= ~np.eye(n, dtype=bool)[None]
    if config.model == "all":
        return pair
    d = positions[:, :, None, :] - positions[:, None, :, :]
    dist = np.sqrt(np.einsum("...i,...i->...", d, d))
    dist = np.where(pair, dist, np.inf)
    if config.model == "range":
        return pair & (dist <= config.range)
    k = min(config.k, max(n - 1, 1))
    nearest = np.argsort(dist, axis=-1)[..., :k]
    heard = np.zeros((s, n, n), dtype=bool)
    np.put_along_axis(heard, nearest, True, axis=-1)
    heard &= pair
    return heard | np.swapaxes(heard, -1, -2)


def reaches(members: np.ndarray, candidates: np.ndarray, config: CommsConfig) -> np.ndarray:
    """(K,) bool: which `candidates` (K, 2) m would hear at least one of the `members` (M, 2) m
    under `config`: within `range` of one (the other models: any, each hears its k nearest)."""
    candidates = np.asarray(candidates, dtype=float).reshape(-1, 2)
    members = np.asarray(members, dtype=float).reshape(-1, 2)
    if not len(members):
        return np.zeros(len(candidates), dtype=bool)
    if config.model != "range":
        return np.ones(len(candidates), dtype=bool)
    d = candidates[:, None, :] - members[None, :, :]
    return np.einsum("kmi,kmi->km", d, d).min(axis=1) <= config.range ** 2


def _roots(adjacency: np.ndarray, active: np.ndarray) -> np.ndarray:
    """(S, N) the smallest index in each active robot's part (N for inactive ones): label
    propagation, each robot taking the smallest label it hears until none changes."""
    s, n = active.shape
    label = np.where(active, np.arange(n)[None, :], n).astype(np.int64)
    reach = adjacency | np.eye(n, dtype=bool)[None]
    for _ in range(n):
        new = np.where(active, np.where(reach, label[:, None, :], n).min(axis=-1), n)
        if np.array_equal(new, label):
            break
        label = new
    return label


def part_count(adjacency: np.ndarray, active: np.ndarray) -> np.ndarray:
    """(S,) how many connected parts each swarm's graph has (0 with no active robot)."""
    n = active.shape[-1]
    return (_roots(adjacency, active) == np.arange(n)[None, :]).sum(axis=-1)


def parts(adjacency: np.ndarray, active: np.ndarray) -> np.ndarray:
    """(S, N) int: the connected part of each active robot (0, 1, ... per swarm; -1 inactive)."""
    s = active.shape[0]
    label = _roots(adjacency, active)
    out = np.full(active.shape, -1, dtype=np.int64)
    for i in range(s):  # renumber 0, 1, ... (a loop over swarms, not robots)
        _, out[i, active[i]] = np.unique(label[i, active[i]], return_inverse=True)
    return out


def _weights(adjacency: np.ndarray, step: float) -> np.ndarray:
    """(S, N, N) consensus weights w_ij of the edges in `adjacency` (Metropolis, or `step`)."""
    if step > 0:
        return adjacency * step
    deg = adjacency.sum(axis=-1)
    bigger = np.maximum(deg[:, :, None], deg[:, None, :])
    return adjacency / (1.0 + bigger)


class ConsensusEstimator:
    """Every robot's estimates of S swarms of N robots (slots; inactive ones carry nothing).

    Args:
        config: the consensus settings.
        rng: draws the lost messages.
    """

    def __init__(self, config: CommsConfig, rng: np.random.Generator | None = None) -> None:
        self.config = config
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self._est: np.ndarray | None = None  # (S, N, 7): r (2), sigma, x (2), sigma x (2)
        self._inputs: np.ndarray | None = None
        self._active: np.ndarray | None = None
        self._together: np.ndarray | None = None  # (S, N, N) who was in whose part
        self.labels: np.ndarray | None = None  # (S, N) each robot's part (its smallest index)
        self.centroid: np.ndarray | None = None  # (S, N, 2) each robot's centroid estimate
        self.m_d: np.ndarray | None = None  # (S, N, 2) each robot's guiding direction
        self.l_hat: np.ndarray | None = None  # (S, N, 2)
        self.pairs: np.ndarray | None = None  # (E, 2) the pairs that hear each other, i < j,
        # of one swarm on the edge list (None on the dense path)

    def _mix(self, values: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """One round of average consensus over (S, N, K) `values`, messages lost at random."""
        w = weights
        if self.config.loss > 0:
            kept = self.rng.random(w.shape) >= self.config.loss
            kept = np.triu(kept, 1)
            w = w * (kept | np.swapaxes(kept, -1, -2))
        return values + w @ values - w.sum(-1)[..., None] * values  # a batched matmul

    def _max(self, values: np.ndarray, adjacency: np.ndarray) -> np.ndarray:
        """One round of max consensus over (S, N) `values` (lost messages as in _mix)."""
        heard = adjacency
        if self.config.loss > 0:
            kept = np.triu(self.rng.random(heard.shape) >= self.config.loss, 1)
            heard = heard & (kept | np.swapaxes(kept, -1, -2))
        return np.maximum(values, np.where(heard, values[:, None, :], -np.inf).max(axis=-1))

    def _rounds(self, adjacency: np.ndarray, active: np.ndarray):
        """This tick's parts (each robot's smallest index) and its rounds of average and max
        consensus: dense, or on the edge list for one swarm of SPARSE_FROM robots or more
        (fleet.core.sparse_rounds)."""
        s, n = active.shape
        if s == 1 and n >= SPARSE_FROM:
            rounds = SparseRounds(adjacency[0], self.config.step, self.config.loss, self.rng)
            self.pairs = rounds.pair_list
            return (rounds.roots(active[0])[None], lambda e: rounds.mix(e[0])[None],
                    lambda v: rounds.max(v[0])[None])
        weights = _weights(adjacency, self.config.step)
        self.pairs = None
        return (_roots(adjacency, active), lambda e: self._mix(e, weights),
                lambda v: self._max(v, adjacency))

    def tick(self, positions: np.ndarray, values: np.ndarray, active: np.ndarray,
             adjacency: np.ndarray | None = None) -> np.ndarray:
        """One control tick: each active robot's m_d^i (S, N, 2) (NaN for inactive ones) from
        `positions` (S, N, 2) m and readings `values` (S, N), its neighbours `adjacency`
        (S, N, N) (default `graph` of the positions)."""
        cfg = self.config
        positions = np.asarray(positions, dtype=float)
        values = np.asarray(values, dtype=float)
        active = np.asarray(active, dtype=bool)
        if adjacency is None:
            adjacency = graph(positions, active, cfg)
        fresh = (self._est is None or not cfg.warm or self._active.shape != active.shape
                 or not np.array_equal(self._active, active))
        labels, mix, most = self._rounds(adjacency, active)
        self.labels = labels
        together = labels[..., :, None] == labels[..., None, :]  # (S, N, N) in one part
        # A robot whose part gained or lost members begins afresh, and with it its whole part
        # (they all changed): see the module's note on splits.
        cold = np.ones(active.shape, dtype=bool) if fresh else np.any(
            together != self._together, axis=-1)
        self._together = together
        where = np.where(active[..., None], positions, 0.0)
        sig = np.where(active, values, 0.0)
        offsets = np.zeros_like(where) if fresh else np.where(
            (active & ~cold)[..., None], positions - self.centroid, 0.0)
        z = np.concatenate([where, sig[..., None], offsets, sig[..., None] * offsets], axis=-1)
        est = z.copy() if fresh else np.where(cold[..., None], z,
                                              self._est + (z - self._inputs))
        d2 = np.full(active.shape, -np.inf)
        for _ in range(cfg.rounds):
            est = mix(est)
            # each robot's offset from its newest centroid estimate: an input that moved, so
            # its averages move by the change (the sums stay the inputs' sums)
            moved = np.where(active[..., None], positions - est[..., 0:2], 0.0)
            change = moved - offsets
            est[..., 3:5] += change
            est[..., 5:7] += sig[..., None] * change
            offsets = moved
            own = np.where(active, np.einsum("...i,...i->...", offsets, offsets), -np.inf)
            d2 = most(np.maximum(d2, own))
        z = np.concatenate([where, sig[..., None], offsets, sig[..., None] * offsets], axis=-1)
        self._est, self._inputs, self._active = est, z, active.copy()
        self.centroid = est[..., 0:2]
        cov = est[..., 5:7] - est[..., 2:3] * est[..., 3:5]  # mean(sigma x) - mean(sigma) mean(x)
        d2 = np.where(np.isfinite(d2) & (d2 > 0), d2, np.nan)
        l_hat = cov / d2[..., None]
        self.l_hat = np.where(active[..., None], l_hat, np.nan)
        norm = np.hypot(l_hat[..., 0], l_hat[..., 1])
        pointing = active & np.isfinite(norm) & (norm > ZERO_L) & (
            together.sum(axis=-1) >= MIN_PART)
        m_d = l_hat / np.where(pointing, norm, 1.0)[..., None]
        previous = self.m_d if self.m_d is not None and self.m_d.shape == m_d.shape else \
            np.full(m_d.shape, np.nan)
        self.m_d = np.where(pointing[..., None], m_d, previous)
        self.m_d = np.where(active[..., None], self.m_d, np.nan)
        return self.m_d
