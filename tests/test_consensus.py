"""The distributed estimator (fleet.core.consensus): every robot's own m_d by consensus with the
robots it hears, against the central law's on the same swarms. Pure math, no I/O."""

from __future__ import annotations

import numpy as np
import pytest

from fleet.core import seeking
from fleet.core.consensus import CommsConfig, ConsensusEstimator, graph, parts, reaches
from fleet.core.sparse_rounds import SPARSE_FROM

SOURCE = np.array([600.0, 400.0])


def swarms(s=6, n=20, spread=100.0, seed=3):
    rng = np.random.default_rng(seed)
    positions = rng.normal(0.0, spread, (s, n, 2))
    values = np.exp(-np.sum((positions - SOURCE) ** 2, axis=-1) / (2 * 500.0 ** 2))
    return positions, values, np.ones((s, n), dtype=bool)


def central(positions, values, active=None):
    l_hat = seeking.ascending_direction(positions, values, None if active is None else
                                        active.astype(float))
    return l_hat / np.linalg.norm(l_hat, axis=-1, keepdims=True)


def worst_angle(m_d, reference, active):
    cos = np.clip(np.einsum("sni,si->sn", m_d, reference), -1.0, 1.0)
    return float(np.degrees(np.arccos(cos[active])).max())


def test_everyone_hearing_everyone_agrees_with_the_central_law_at_once():
    positions, values, active = swarms()
    est = ConsensusEstimator(CommsConfig(model="all", rounds=50))
    m_d = est.tick(positions, values, active)
    assert worst_angle(m_d, central(positions, values), active) < 1.0
    np.testing.assert_allclose(est.centroid, np.broadcast_to(
        positions.mean(axis=1)[:, None, :], est.centroid.shape), atol=1e-6)


def test_a_connected_range_graph_converges_over_the_ticks_with_warm_starts():
    positions, values, active = swarms(n=30, spread=80.0)
    cfg = CommsConfig(model="range", range=200.0, rounds=20)
    assert (parts(graph(positions, active, cfg), active).max(axis=1) == 0).all()  # connected
    est = ConsensusEstimator(cfg)
    angles = []
    for _ in range(15):
        angles.append(worst_angle(est.tick(positions, values, active),
                                  central(positions, values), active))
    assert angles[-1] < 1.0 and angles[-1] < angles[0]


def test_lost_messages_keep_the_average_and_still_converge():
    positions, values, active = swarms(n=25, spread=60.0)
    est = ConsensusEstimator(CommsConfig(model="knn", k=5, rounds=20, loss=0.2),
                             np.random.default_rng(7))
    for _ in range(30):
        m_d = est.tick(positions, values, active)
    # the centroid estimates average to the true centroid: a lost exchange is skipped both ways
    np.testing.assert_allclose(est.centroid.mean(axis=1), positions.mean(axis=1), atol=1e-6)
    assert worst_angle(m_d, central(positions, values), active) < 2.0


def test_a_split_swarm_seeks_as_two_each_on_its_own_readings():
    rng = np.random.default_rng(5)
    left = rng.normal([-1000.0, 0.0], 40.0, (10, 2))
    right = rng.normal([1000.0, 0.0], 40.0, (10, 2))
    positions = np.concatenate([left, right])[None]
    values = np.exp(-np.sum((positions - SOURCE) ** 2, axis=-1) / (2 * 800.0 ** 2))
    active = np.ones((1, 20), dtype=bool)
    cfg = CommsConfig(model="range", range=300.0, rounds=50)
    labels = parts(graph(positions, active, cfg), active)
    assert sorted(set(labels[0].tolist())) == [0, 1]
    est = ConsensusEstimator(cfg)
    for _ in range(5):
        m_d = est.tick(positions, values, active)
    for part in (0, 1):
        mine = (labels == part)
        ref = central(positions[:, mine[0]], values[:, mine[0]])
        assert worst_angle(m_d[:, mine[0]], ref, np.ones((1, mine.sum()), dtype=bool)) < 1.0


def test_a_swarm_that_splits_after_agreeing_seeks_on_each_part_s_own_averages():
    # Warm starts keep each part's sum of estimates minus inputs: while connected every
    # estimate tends to the whole swarm's average, so a part cut off would keep believing in
    # the whole swarm's centroid. A part whose membership changed begins afresh instead.
    rng = np.random.default_rng(9)
    left = rng.normal([-150.0, 0.0], 30.0, (8, 2))
    right = rng.normal([150.0, 0.0], 30.0, (8, 2))
    together = np.concatenate([left, right])[None]
    apart = together + np.where(np.arange(16) < 8, -800.0, 800.0)[None, :, None] * [1.0, 0.0]
    active = np.ones((1, 16), dtype=bool)
    cfg = CommsConfig(model="range", range=400.0, rounds=30)
    assert parts(graph(together, active, cfg), active).max() == 0
    assert parts(graph(apart, active, cfg), active).max() == 1
    values = lambda p: np.exp(-np.sum((p - SOURCE) ** 2, axis=-1) / (2 * 800.0 ** 2))  # noqa
    est = ConsensusEstimator(cfg)
    for _ in range(10):
        est.tick(together, values(together), active)
    for _ in range(5):
        m_d = est.tick(apart, values(apart), active)
    for part in (slice(0, 8), slice(8, 16)):
        np.testing.assert_allclose(est.centroid[0, part],
                                   np.tile(apart[0, part].mean(axis=0), (8, 1)), atol=1e-6)
        ref = central(apart[:, part], values(apart)[:, part])
        assert worst_angle(m_d[:, part], ref, np.ones((1, 8), dtype=bool)) < 1.0
    # and joined again: the whole swarm's averages
    for _ in range(5):
        m_d = est.tick(together, values(together), active)
    np.testing.assert_allclose(est.centroid[0], np.tile(together[0].mean(axis=0), (16, 1)),
                               atol=1e-6)
    assert worst_angle(m_d, central(together, values(together)), active) < 1.0


def test_an_inactive_robot_has_no_estimate_and_is_heard_by_no_one():
    positions, values, active = swarms(s=1, n=10)
    active[0, 3] = False
    adjacency = graph(positions, active, CommsConfig())
    assert not adjacency[0, 3].any() and not adjacency[0, :, 3].any()
    m_d = ConsensusEstimator(CommsConfig(rounds=50)).tick(positions, values, active)
    assert np.isnan(m_d[0, 3]).all()
    assert worst_angle(m_d, central(positions, values, active), active) < 1.0


@pytest.mark.parametrize("kwargs", [{"model": "mesh"}, {"range": 0.0}, {"rounds": 0},
                                    {"loss": 1.0}, {"step": 1.5}])
def test_bad_settings_are_refused_naming_them(kwargs):
    with pytest.raises(ValueError, match="comms"):
        CommsConfig(**kwargs)


@pytest.mark.parametrize("pair", [False, True])
def test_a_robot_cut_off_alone_or_in_a_pair_holds_the_direction_it_had(pair):
    # Alone, a robot's offset from its own centroid estimate and its covariance are at best
    # rounding, whose ratio points anywhere; a pair sees the gradient only along its line. One
    # or two robots cannot tell a gradient (the central law needs three): they hold the last
    # m_d.
    rng = np.random.default_rng(11)
    n = 6
    start = rng.normal([300.0, 200.0], 40.0, (1, n, 2))
    values = lambda p: np.exp(-np.sum((p - SOURCE) ** 2, axis=-1) / (2 * 800.0 ** 2))  # noqa
    active = np.ones((1, n), dtype=bool)
    cfg = CommsConfig(model="range", range=300.0, rounds=20)
    est = ConsensusEstimator(cfg)
    for _ in range(5):
        held = est.tick(start, values(start), active).copy()
    gone = [0, 1] if pair else [0]
    assert worst_angle(held, central(start, values(start)), active) < 1.0
    for k in range(1, 200):  # on at 23.7 m/s, 20 Hz, across the north axis (x = 0)
        positions = start.copy()
        positions[0, gone] = [-100.0, -900.0] + 1.185 * k * np.array([np.cos(0.3),
                                                                      np.sin(0.3)])
        positions[0, gone[1:]] += [5.0, 60.0]  # the pair's second a little apart, in range
        m_d = est.tick(positions, values(positions), active)
        assert parts(graph(positions, active, cfg), active).max() == 1  # cut off
        np.testing.assert_allclose(m_d[0, gone], held[0, gone], atol=1e-9)


def test_a_vehicle_back_from_a_loss_reaches_the_swarm_only_within_range_of_one_of_them():
    members = np.array([[0.0, 0.0], [80.0, 0.0], [40.0, 60.0]])
    candidates = np.array([[40.0, -90.0], [40.0, -120.0], [200.0, 0.0], [179.0, 0.0]])
    near = reaches(members, candidates, CommsConfig(model="range", range=100.0))
    assert near.tolist() == [True, False, False, True]
    for model in ("all", "knn"):
        assert reaches(members, candidates, CommsConfig(model=model)).all()
    assert not reaches(members[:0], candidates, CommsConfig()).any()


@pytest.mark.parametrize("model", ["range", "knn"])
def test_one_large_swarm_runs_the_same_rounds_on_its_edge_list(model):
    # From SPARSE_FROM robots one swarm runs on a k-d tree and its edges (fleet.core.
    # sparse_rounds); two copies of it run dense: the same graph, parts and estimates
    n = SPARSE_FROM + 22
    rng = np.random.default_rng(4)
    positions = rng.uniform(-300.0, 300.0, (1, n, 2))
    positions[0, :10] += 2000.0  # a part of its own
    values = np.exp(-np.sum((positions - SOURCE) ** 2, axis=-1) / (2 * 500.0 ** 2))
    active = np.ones((1, n), dtype=bool)
    active[0, 5] = False
    cfg = CommsConfig(model=model, range=90.0, k=4, rounds=10)
    two = (np.repeat(positions, 2, axis=0), np.repeat(values, 2, axis=0),
           np.repeat(active, 2, axis=0))
    np.testing.assert_array_equal(graph(positions, active, cfg)[0], graph(*two[::2], cfg)[0])
    sparse, dense = ConsensusEstimator(cfg), ConsensusEstimator(cfg)
    for k in range(4):
        moved = positions + 3.0 * k
        a = sparse.tick(moved, values, active)
        b = dense.tick(np.repeat(moved, 2, axis=0), *two[1:])
        np.testing.assert_array_equal(sparse.labels[0], dense.labels[0])
        np.testing.assert_allclose(a[0], b[0], atol=1e-9)
    assert parts(graph(positions, active, cfg), active).max() >= 1
    assert np.isnan(a[0, 5]).all() and np.isfinite(a[0, 20:]).all()


def test_lost_messages_on_the_edge_list_keep_the_average():
    n = SPARSE_FROM + 10
    positions, values, active = swarms(s=1, n=n, spread=60.0)
    est = ConsensusEstimator(CommsConfig(model="range", range=150.0, rounds=20, loss=0.3),
                             np.random.default_rng(2))
    for _ in range(30):
        m_d = est.tick(positions, values, active)
    np.testing.assert_allclose(est.centroid[0].mean(axis=0), positions[0].mean(axis=0),
                               atol=1e-6)
    assert worst_angle(m_d, central(positions, values), active) < 5.0
