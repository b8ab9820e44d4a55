"""The feed-forward of omega_d (paper eq. 13, A_i ~ omega_d): the estimate from the turn of m_d,
its filter, saturation and fade; one implementation for the station's controller and fleet sim."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleet.core import feedforward
from fleet.core.controller import ControllerConfig, SwarmController
from fleet.core.fields import GaussianField


def turning(rate: float, dt: float, ticks: int) -> list[np.ndarray]:
    return [np.array([math.cos(rate * dt * k), math.sin(rate * dt * k)]) for k in range(ticks)]


def test_the_estimate_follows_a_steady_turn_of_the_guiding_direction():
    est = feedforward.TurnEstimate(tau=0.2, limit=10.0)
    out = [est.update(m, True, 0.1) for m in turning(0.8, 0.1, 40)]
    assert out[0] == 0.0  # one direction is no turn yet
    assert out[-1] == pytest.approx(0.8, rel=1e-6)  # the filter has settled on omega_d
    assert 0.0 < out[2] < 0.8  # and got there gradually (a low-pass, tau two ticks)


def test_the_estimate_turns_the_short_way_across_pi_and_is_saturated():
    est = feedforward.TurnEstimate(tau=0.1, limit=10.0)
    for m in turning(-1.5, 0.1, 60):  # clockwise, through +-pi many times
        a = est.update(m, True, 0.1)
    assert a == pytest.approx(-1.5, rel=1e-6)
    capped = feedforward.TurnEstimate(tau=0.1, limit=0.5)
    for m in turning(3.0, 0.1, 30):
        a = capped.update(m, True, 0.1)
    assert a == pytest.approx(0.5)


def test_a_direction_held_or_untrusted_feeds_nothing_forward_but_keeps_the_estimate():
    est = feedforward.TurnEstimate(tau=0.1, limit=10.0)
    directions = turning(0.5, 0.1, 32)
    for m in directions[:30]:
        est.update(m, True, 0.1)
    assert est.update(directions[30], True, 0.1, weight=0.0) == 0.0  # faded out ...
    assert est.value == pytest.approx(0.5)  # ... while the estimate still follows
    # a held direction (not valid) is no turn: the estimate stays, and the next valid one
    # starts the difference afresh instead of reading the jump as a turn
    assert est.update(np.array([0.0, -1.0]), False, 0.1) == pytest.approx(0.5)
    assert est.update(directions[31], True, 0.1) == pytest.approx(0.5)


def test_trust_fades_with_the_readings_noise():
    positions = np.array([[0.0, 0], [10, 0], [0, 10], [-10, -5]])
    noise = feedforward.noise_level(0.01, positions)
    l_hat = np.array([1.0, 0.0])
    assert feedforward.trust(l_hat * 1.0 * noise, noise, True) == 0.0
    assert feedforward.trust(l_hat * 3.0 * noise, noise, True) == pytest.approx(0.5)
    assert feedforward.trust(l_hat * 9.0 * noise, noise, True) == 1.0
    assert feedforward.trust(l_hat, 0.0, True) == 1.0  # no noise: full trust
    assert feedforward.trust(l_hat, 0.0, False) == 0.0  # a held direction: none


def test_the_controller_adds_the_estimate_to_every_turn_rate():
    field = GaussianField(peak=1.0, centre=(0.0, 0.0))  # std 10 m
    ring = 2.0 * np.stack([np.cos(np.arange(5) * 1.3), np.sin(np.arange(5) * 1.3)], axis=1)
    plain = SwarmController(ControllerConfig(k_gamma=1.0), field)
    fed = SwarmController(ControllerConfig(k_gamma=1.0, feed_forward="estimate",
                                           feed_tau=0.05), field)
    headings = np.zeros(5)
    swarm = np.array([5.0, 0.0]) + ring
    for k in range(30):  # the whole swarm turns about the peak: m_d turns at 0.5 rad/s
        a = 0.5 * 0.1 * k
        pos = swarm @ np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
        values = field.value(pos)
        a, _ = plain.tick(0.1 * k, 0.0, np.arange(1, 6), pos, headings, np.zeros(5), values)
        b, _ = fed.tick(0.1 * k, 0.0, np.arange(1, 6), pos, headings, np.zeros(5), values)
    assert a.feed_forward == 0.0
    assert b.feed_forward == pytest.approx(0.5, rel=1e-3)
    np.testing.assert_allclose(b.omega, a.omega + b.feed_forward)


@pytest.mark.slow
def test_with_the_exact_feed_forward_a_swarm_parks_where_its_own_l_hat_vanishes():
    """Why no feed-forward shrinks the orbit much: with A = omega_d every heading tracks m_d,
    the robots fly in parallel, the formation freezes, and the centroid settles where L_hat of
    that formation is 0. For an uneven formation that point is off the source (the readings'
    curvature across it), and the 'orbit' is that offset, not a lag the law could remove."""
    from fleet.core import seeking
    from fleet.sim import dynamics as sim
    from fleet.sim import swarms

    field = GaussianField.isotropic(1.0, (0.0, 0.0), 10.0)
    pos, head = swarms.random_swarms(100, 5, centroid_std=20.0, radius=(0.5, 2.0), seed=0)
    res = sim.simulate(field, pos, sim.UnicycleDynamics(feed_forward="exact"), 300.0, head,
                       dt=0.05, epsilons=(1.0,))
    x = res.final_positions - res.final_positions.mean(axis=1, keepdims=True)

    def l_hat(c):
        p = c[:, None, :] + x
        return seeking.ascending_direction(p, field.value(p))

    c = np.zeros((100, 2))  # Newton from the source to the zero of L_hat(., X)
    for _ in range(30):
        jac = np.stack([(l_hat(c + [1e-4, 0.0]) - l_hat(c)) / 1e-4,
                        (l_hat(c + [0.0, 1e-4]) - l_hat(c)) / 1e-4], axis=-1)
        c = c - np.linalg.solve(jac, l_hat(c)[..., None])[..., 0]
    offset = np.linalg.norm(c, axis=1)
    orbit = res.stats.orbit_radius
    assert np.corrcoef(orbit, offset)[0, 1] > 0.95
    assert abs(np.median(orbit - offset)) < 0.1  # metres
    missed = np.isnan(res.stats.first_time[:, 0])
    assert np.all(offset[missed] > 1.0)  # those that never came within 1 m park beyond it
