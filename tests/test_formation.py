"""The formation rules of the core: who enters the sums, how one flies back, the rigid orbit."""

from __future__ import annotations

import numpy as np

from fleet.core import formation
from fleet.core.fields import GaussianField
from fleet.core.lock import LockWatch, break_lock, core_members


def ring(n: int, radius: float, centre=(0.0, 0.0)) -> np.ndarray:
    a = 2 * np.pi * np.arange(n) / n
    return np.asarray(centre) + radius * np.stack([np.cos(a), np.sin(a)], axis=1)


def test_a_vehicle_enters_the_sums_only_within_the_spread_plus_the_margin():
    members = ring(4, 50.0)  # D = 50 m
    candidates = np.array([[0.0, 95.0], [0.0, 108.0], [-300.0, 0.0]])
    assert formation.inside(members, candidates, margin=60.0).tolist() == [True, True, False]
    assert formation.inside(members, candidates, margin=50.0).tolist() == [True, False, False]
    # With fewer than three members there is no formation to protect: all come in.
    assert formation.inside(members[:2], candidates, margin=60.0).all()


def test_flying_back_turns_each_vehicle_toward_the_centre_the_short_way():
    positions = np.array([[0.0, -500.0], [0.0, -500.0], [500.0, 0.0]])
    headings = np.array([0.0, np.pi, np.pi / 2])  # East, West, North
    omega = formation.toward(positions, headings, np.zeros(2), k_gamma=0.5, max_rate=0.4)
    assert omega[0] > 0 and omega[1] < 0  # centre is North of both: left, then right
    assert omega[2] > 0  # heading North at (500, 0): the centre is West, turn left
    assert np.all(np.abs(omega) <= 0.4)
    aligned = formation.toward(np.array([[0.0, -100.0]]), np.array([np.pi / 2]), np.zeros(2), 1.0)
    assert abs(aligned[0]) < 1e-12


def rigid_orbit(watch, offsets, field, radius=300.0, steps=800):
    """Fly a rigid formation on a circle of `radius` about the field's source, headings along
    the circle; returns whether the watch ever saw a lock."""
    locked = False
    ids = np.arange(1, len(offsets) + 1)
    for k in range(steps):
        a = 2 * np.pi * 1.1 * k / steps
        centre = radius * np.array([np.cos(a), np.sin(a)])
        positions = centre + offsets
        m_d = np.array([-np.sin(a), np.cos(a)])
        locked |= watch.update(ids, positions, m_d, field.value(positions))
    return locked


def test_a_rigid_formation_circling_without_progress_is_a_lock_and_a_shifting_one_is_not():
    field = GaussianField.isotropic(1.0, (0.0, 0.0), 400.0)
    stretched = np.array([[-150.0, 0], [-80, 10], [0, 0], [80, -10], [150, 0]])
    assert rigid_orbit(LockWatch(), stretched, field)
    watch, ids, locked = LockWatch(), np.arange(1, 6), False
    for k in range(800):  # the same turn, but the formation reshapes as it goes
        a = 2 * np.pi * 1.1 * k / 800
        positions = 300.0 * np.array([np.cos(a), np.sin(a)]) + stretched * (1 + 0.5 * np.sin(a))
        locked |= watch.update(ids, positions, np.array([-np.sin(a), np.cos(a)]),
                               field.value(positions))
    assert not locked


def test_a_swarm_climbing_the_field_is_no_lock():
    field = GaussianField.isotropic(1.0, (0.0, 0.0), 400.0)
    watch, ids, locked = LockWatch(), np.arange(1, 6), False
    offsets = ring(5, 40.0)
    for k in range(800):  # spiralling in: m_d turns, but the readings rise
        a = 2 * np.pi * 1.5 * k / 800
        centre = (900.0 - k) * np.array([np.cos(a), np.sin(a)])
        positions = centre + offsets
        locked |= watch.update(ids, positions, -centre / np.linalg.norm(centre),
                               field.value(positions))
    assert not locked


def test_breaking_a_lock_keeps_the_core_and_sends_the_stragglers_back():
    positions = np.array([[0.0, 0], [20, 0], [0, 20], [-20, -10], [400, 0]])
    assert core_members(positions, margin=60.0).tolist() == [True, True, True, True, False]
    assert core_members(ring(5, 50.0), margin=60.0).all()  # compact: nobody to send back


def test_a_compact_formation_still_locked_contracts_by_its_farthest_vehicle():
    # four aircraft within the core's spread plus the margin: step 1 finds nobody
    positions = np.array([[0.0, 0], [30, 0], [0, 30], [-45, -45]])
    assert core_members(positions, margin=60.0).all()
    keep, margin = break_lock(positions, margin=60.0)
    assert keep.tolist() == [True, True, True, False]  # the farthest from the centroid leaves
    assert margin == 0.0  # and may come back only inside the core's own spread
    core = positions[keep]
    spread = formation.rejoin_radius(core, 0.0)
    # where it is now it may not enter; at the core's centroid it may
    assert not formation.inside(core, positions[~keep], 0.0).any()
    assert formation.inside(core, core.mean(axis=0, keepdims=True), 0.0).all()
    assert spread < formation.rejoin_radius(positions, 0.0)


def test_breaking_a_lock_sends_stragglers_back_with_the_margin_and_spares_a_core_of_three():
    positions = np.array([[0.0, 0], [20, 0], [0, 20], [-20, -10], [400, 0]])
    keep, margin = break_lock(positions, margin=60.0)
    assert keep.tolist() == [True, True, True, True, False] and margin == 60.0
    keep, _ = break_lock(ring(3, 200.0), margin=60.0)
    assert keep.all()  # three are the least that seek: nobody leaves
