"""The simulator against the paper's facts, and its two integrators against each other."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.core import seeking
from fleet.core.fields import GaussianField
from fleet.errors import MissionError
from fleet.mission.layout import layout
from fleet.sim import dynamics as sim
from fleet.sim import swarms
from fleet.sim.stats import crossing_fraction

PAPER_FIELD = GaussianField.isotropic(peak=1.0, std=10.0)
# Free dynamics move at |L_hat| <= peak/std * e^-1/2: with peak 1 that is centimetres per second.
# A stronger peak only rescales time, so the free-dynamics tests use one to stay fast.
FAST_FIELD = GaussianField.isotropic(peak=50.0, std=10.0)

seeds = st.integers(0, 2**31 - 1)


def non_degenerate(count, robots, seed, radius):
    """Random swarms within ~25 m (where the field is not flat) with degeneracy >= 0.2."""
    rng = np.random.default_rng(seed)
    pos, head = swarms.random_swarms(4 * count, robots, centroid_std=8.0, radius=radius, seed=rng)
    keep = seeking.degeneracy(pos) >= 0.2
    return pos[keep][:count], head[keep][:count]


@pytest.mark.slow
@settings(max_examples=12, deadline=None)
@given(seed=seeds, k_gamma=st.floats(0.3, 5.0), speed=st.floats(0.3, 3.0),
       robots=st.integers(3, 7))
def test_unicycle_geometry_deforms_at_most_2pi_ur_over_k(seed, k_gamma, speed, robots):
    pos, head = swarms.random_swarms(6, robots, centroid_std=15.0, radius=(0.3, 4.0), seed=seed)
    dyn = sim.UnicycleDynamics(speed=speed, k_gamma=k_gamma, heading="augmented")
    res = sim.simulate(PAPER_FIELD, pos, dyn, 40.0, head, dt=min(0.05, 0.2 / k_gamma))
    # Corollary A.2, checked at every RK4 step (the tracker takes the max over all of them).
    assert np.all(res.stats.deformation <= dyn.deformation_bound + 1e-9)
    # Lemma A.1 itself: relative headings decay exactly as exp(-k t) in the augmented system.
    # (the headings as eq. 9 starts them: each within pi of theta_d(0))
    start = sim._System(PAPER_FIELD, dyn, pos, head).state0[1]
    rel0 = start - start[:, :1]
    rel = res.final_headings - res.final_headings[:, :1]
    np.testing.assert_allclose(rel, rel0 * np.exp(-k_gamma * 40.0), atol=1e-6)


def test_deformation_bound_is_not_vacuous_for_a_low_gain():
    pos, head = swarms.random_swarms(50, 5, centroid_std=15.0, radius=(0.5, 2.0), seed=3)
    dyn = sim.UnicycleDynamics(speed=1.0, k_gamma=0.5, heading="augmented")
    res = sim.simulate(PAPER_FIELD, pos, dyn, 60.0, head, dt=0.05)
    assert res.stats.deformation.max() > 0.3 * dyn.deformation_bound


@pytest.mark.slow
@settings(max_examples=10, deadline=None)
@given(seed=seeds, epsilon=st.floats(0.01, 5.0), robots=st.integers(3, 7))
def test_free_dynamics_with_exact_L_reach_any_epsilon(seed, epsilon, robots):
    # Near the source the distance shrinks at a rate >= peak/std^2 * degeneracy^2 = 0.02/s, so
    # 0.01 m from 25 m takes under 400 s; the field's rates (<= 0.5/s) allow RK4 steps of 1 s.
    pos, _ = non_degenerate(4, robots, seed, radius=(0.3, 5.0))
    res = sim.simulate(FAST_FIELD, pos, sim.FreeDynamics(exact=True), 1500.0, dt=1.0,
                       epsilons=[epsilon])
    assert np.all(np.isfinite(res.stats.first_time))
    assert np.all(res.stats.stays)  # sigma(r_c) only grows, so the distance only shrinks


@pytest.mark.slow
@settings(max_examples=10, deadline=None)
@given(seed=seeds, epsilon=st.floats(0.05, 5.0), robots=st.integers(3, 7))
def test_free_dynamics_with_L_hat_reach_epsilon_for_small_swarms(seed, epsilon, robots):
    # Corollary 3.2: L_hat works once D <= D*(epsilon). L_hat vanishes at a point about D/2
    # from the source for lopsided swarms (seen: 0.52 m for D = 1 m), so robots within
    # epsilon/2 of their centroid keep it inside epsilon/4.
    pos, _ = non_degenerate(4, robots, seed, radius=(0.05 * epsilon, 0.5 * epsilon))
    res = sim.simulate(FAST_FIELD, pos, sim.FreeDynamics(), 1500.0, dt=1.0, epsilons=[epsilon])
    assert np.all(np.isfinite(res.stats.first_time))


@pytest.mark.slow
@settings(max_examples=6, deadline=None)
@given(seed=seeds, epsilon=st.floats(0.2, 4.0), exact=st.booleans())
def test_rk4_and_solve_ivp_agree_on_free_dynamics_times(seed, epsilon, exact):
    # The approach is monotone here, so the crossing is transversal and the time is a smooth
    # function of the trajectory: RK4 at 0.1 s (local error ~1e-9 at these rates) and solve_ivp at
    # rtol 1e-9 must agree far below 1 ms.
    pos, _ = non_degenerate(2, 5, seed, radius=(0.3, 1.5))
    dyn = sim.FreeDynamics(exact=exact)
    rk4 = sim.simulate(FAST_FIELD, pos, dyn, 300.0, dt=0.1, epsilons=[epsilon])
    for i in range(len(pos)):
        ref = sim.simulate_reference(FAST_FIELD, pos[i], dyn, 300.0, epsilons=[epsilon],
                                     rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(rk4.stats.first_time[i], ref.first_time[0], atol=1e-3)


@pytest.mark.slow
def test_rk4_and_solve_ivp_agree_on_unicycle_times():
    # Transversal crossings happen at ~u_r, RK4 at 0.05 s is ~1e-6 m off, so times agree to
    # ~1e-5 s; 1 ms leaves a wide margin. A swarm that grazes epsilon (distance minimum just at
    # epsilon) can count the graze with one integrator and not the other, so allow one in ten.
    pos, head = swarms.random_swarms(12, 5, centroid_std=20.0, radius=(0.5, 2.0), seed=11)
    dyn = sim.UnicycleDynamics(heading="augmented")
    rk4 = sim.simulate(PAPER_FIELD, pos, dyn, 60.0, head, dt=0.05)
    ref = np.vstack([
        sim.simulate_reference(PAPER_FIELD, pos[i], dyn, 60.0, head[i], rtol=1e-8,
                               atol=1e-8).first_time
        for i in range(len(pos))
    ])
    both = np.isfinite(ref) & np.isfinite(rk4.stats.first_time)
    assert both.mean() > 0.8
    err = np.abs(rk4.stats.first_time - ref)[both]
    assert np.mean(err < 1e-3) >= 0.9
    assert np.median(err) < 1e-4


def test_paper_swarms_mostly_reach_epsilon_one_no_faster_than_a_straight_line():
    pos, head = swarms.random_swarms(100, 5, centroid_std=20.0, radius=(0.5, 2.0), seed=0)
    res = sim.simulate(PAPER_FIELD, pos, sim.UnicycleDynamics(), 150.0, head, dt=0.1)
    s = res.stats
    reached = np.isfinite(s.first_time).mean(axis=0)
    assert reached[0] >= 0.9 and reached[1] >= 0.95
    ratio = s.time_ratio(1.0)
    finite = ratio[np.isfinite(ratio)]
    # The centroid moves at most u_r, so (d0 - eps)/u_r is a true lower bound on the time.
    assert finite.min() >= 1.0 - 1e-6
    assert 1.0 <= np.median(finite) <= 1.3
    # Near the source they orbit: a radius of the order of u_r/k_gamma, not a drift away.
    assert np.median(s.orbit_radius) < 2.0


def test_free_swarm_positions_move_rigidly_with_the_centroid():
    pos, _ = non_degenerate(5, 5, 1, radius=(0.5, 2.0))
    res = sim.simulate(FAST_FIELD, pos, sim.FreeDynamics(), 50.0, dt=0.5, record=[0, 1])
    offsets = res.positions - res.positions.mean(axis=2, keepdims=True)
    np.testing.assert_allclose(offsets, np.broadcast_to(offsets[:, :1], offsets.shape), atol=1e-9)
    assert np.all(res.stats.deformation == 0.0)


def test_crossing_time_is_exact_on_a_straight_constant_speed_path():
    # Centroid from (3, 0) to (1, 0) in one step of 2 s at 1 m/s: it crosses 2 m at 1 s.
    c0, c1 = np.array([[3.0, 0.0]]), np.array([[1.0, 0.0]])
    v = np.array([[-1.0, 0.0]])
    tau = crossing_fraction(c0, c1, v, v, 2.0, np.zeros(2), np.array([2.0]))
    assert tau[0] == pytest.approx(0.5, abs=1e-7)


def test_turn_rate_limit_caps_the_heading_rate():
    pos, head = swarms.random_swarms(10, 5, centroid_std=15.0, seed=5)
    dyn = sim.UnicycleDynamics(k_gamma=5.0, max_rate=0.3)
    res = sim.simulate(PAPER_FIELD, pos, dyn, 2.0, head, dt=0.01)
    assert np.all(np.abs(res.final_headings - head) <= 0.3 * 2.0 + 1e-9)


def test_random_swarms_are_reproducible_and_centred():
    a = swarms.random_swarms(20, 5, centroid_mean=(3.0, -2.0), centroid_std=10.0, seed=7)
    b = swarms.random_swarms(20, 5, centroid_mean=(3.0, -2.0), centroid_std=10.0, seed=7)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[0].shape == (20, 5, 2) and a[1].shape == (20, 5)
    assert np.all(np.abs(a[1]) <= np.pi)


def test_degenerate_swarms_are_nearly_collinear():
    pos, _ = swarms.degenerate_swarms(20, 5, thickness=0.02, seed=1)
    assert np.all(seeking.degeneracy(pos) < 0.05)


def test_layouts_place_vehicles_as_named():
    pos, head = layout(4, "circle", centre=(10.0, 5.0), radius=20.0, seed=1)
    np.testing.assert_allclose(np.linalg.norm(pos - [10.0, 5.0], axis=1), 20.0)
    assert seeking.degeneracy(pos) == pytest.approx(1 / np.sqrt(2))
    pos, _ = layout(5, "line", radius=10.0, headings=0.5)
    assert seeking.degeneracy(pos) == pytest.approx(0.0, abs=1e-12)
    pos, _ = layout(6, "random", radius=30.0, seed=2)
    d = np.linalg.norm(pos, axis=1)
    assert np.all((d >= 7.5) & (d <= 30.0))
    pos, head = layout(3, "explicit", positions=[[0, 0], [1, 0], [0, 1]],
                              headings=[0.0, 1.0, 2.0])
    np.testing.assert_array_equal(head, [0.0, 1.0, 2.0])


@pytest.mark.parametrize("kwargs", [
    {"kind": "spiral"},
    {"kind": "explicit"},
    {"kind": "explicit", "positions": [[0, 0], [1, 1]]},
    {"kind": "circle", "radius": -1.0},
    {"kind": "circle", "headings": [0.0, 1.0]},
])
def test_bad_layouts_raise_mission_errors(kwargs):
    with pytest.raises(MissionError):
        layout(3, **kwargs)


@pytest.mark.slow
def test_outages_leave_the_sums_and_the_rejoin_gate_keeps_late_joiners_from_spoiling_them():
    """Robot 5 of every swarm joins 40 s late from where it started: admitted at once it drags
    the centroid estimate around (the paper's "robots may be added", unguarded); entering the
    sums only inside the formation, the swarms converge as without it."""
    from fleet.sim.outages import Outage, simulate_outages

    field = GaussianField.isotropic(1.0, (0.0, 0.0), 10.0)
    pos, head = swarms.random_swarms(60, 5, centroid_std=20.0, radius=(1.0, 5.0), seed=4)
    dyn = sim.UnicycleDynamics(1.0, 1.0, heading="wrapped")
    late = [Outage(4, 0.0, 40.0)]
    gate = simulate_outages(field, pos, head, dyn, 150.0, late, "gate", dt=0.02)
    immediate = simulate_outages(field, pos, head, dyn, 150.0, late, "immediate", dt=0.02)
    clean = simulate_outages(field, pos, head, dyn, 150.0, [], "gate", dt=0.02)
    reached = {name: np.mean(np.isfinite(r.stats.first_time[:, 1]))
               for name, r in (("gate", gate), ("immediate", immediate), ("clean", clean))}
    assert reached["gate"] >= reached["clean"] - 0.05
    assert np.median(gate.stats.orbit_radius) < 0.5 * np.median(immediate.stats.orbit_radius)
    # Out of contact a robot leaves the sums: the centroid is the others' from the start.
    np.testing.assert_allclose(gate.centroids[:, 0], pos[:, :4].mean(axis=1))
