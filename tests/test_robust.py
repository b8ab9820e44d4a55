"""The noise-robust L_hat (fleet.core.robust), the faint-plume search (fleet.core.search) and
the guidance that joins them (fleet.core.guidance): pure math, no I/O."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleet.core import feedforward, robust, search, seeking
from fleet.core.fields import GaussianField, GaussianSumField, QuadraticField, length_scale
from fleet.core.guidance import Guidance, GuidanceConfig
from fleet.sim.sampled import arc


def test_without_noise_the_filter_is_the_identity():
    filt = robust.LhatFilter(hessian=0.01, speed=1.0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        l_hat = rng.normal(size=2)
        assert np.array_equal(filt.update(l_hat, 0.0, 0.1), l_hat)
    assert math.isinf(filt.snr())


def test_the_filter_takes_out_noise_and_knows_its_own_error():
    """A steady L of 0.01 read with an error of std 0.02 a tick: the filtered error is several
    times smaller than the raw one, and no larger than the variance the filter reports (which
    allows for an L that moves, as the average's matches its own)."""
    rng = np.random.default_rng(1)
    truth, noise, h, u, dt = np.array([0.01, 0.0]), 0.02, 0.01, 1.0, 0.1
    filt = robust.LhatFilter(hessian=h, speed=u, shape=(2000,))
    for _ in range(200):
        z = truth + rng.normal(0.0, noise / math.sqrt(2), (2000, 2))  # total std `noise`
        est = filt.update(z, noise**2, dt)
    err = np.linalg.norm(est - truth, axis=-1)
    assert np.sqrt(filt.variance[0]) / 2 < np.sqrt(np.mean(err**2)) < np.sqrt(filt.variance[0])
    # steady state: the time constant sqrt(r) / (H u) = 2 s, i.e. about 20 ticks averaged
    assert np.sqrt(np.mean(err**2)) < noise / 4
    average = robust.LhatAverage(tau=10.0, shape=(2000,))
    for _ in range(400):
        est = average.update(truth + rng.normal(0.0, noise / math.sqrt(2), (2000, 2)),
                             noise**2, dt)
    err = np.linalg.norm(est - truth, axis=-1)
    assert np.sqrt(np.mean(err**2)) == pytest.approx(np.sqrt(average.variance[0]), rel=0.1)
    assert np.mean(average.snr() > feedforward.FADE[1]) > 0.5  # 0.01 stands out at last


def test_heading_noise_adds_to_the_measurement_variance():
    l_hat = np.array([3.0, 4.0])
    assert robust.measurement_variance(0.5, l_hat) == pytest.approx(0.25)
    bound = math.radians(10)
    assert robust.measurement_variance(0.0, l_hat, bound) == pytest.approx(25 * bound**2 / 3)


def fly_search(sr: search.Search, steps: int, dt: float = 0.1, speed: float = 1.0):
    """A centroid that flies exactly the direction the search gives, untrusted throughout."""
    c, path = np.zeros(2), [np.zeros(2)]
    for _ in range(steps):
        active, direction, _ = sr.update(np.float64(0.0), True, c, 1.0, np.float64(0.0), dt)
        assert active
        c = c + speed * dt * direction
        path.append(c)
    return np.array(path)


def test_the_search_flies_an_expanding_square_turning_left():
    sr = search.Search(speed=1.0, k_gamma=1.0, scale=10.0)
    a = float(search.default_spacing(1.0, 1.0, 1.0, 10.0))
    assert a == 10.0  # max(2 D = 2, 2 pi u / k = 6.3, l = 10)
    path = fly_search(sr, 650)  # legs a, a, 2a, 2a: 60 m at 0.1 m a tick, and a bit more
    corners = [np.array(p) for p in ((10, 0), (10, 10), (-10, 10), (-10, -10))]
    for corner in corners:
        assert np.min(np.linalg.norm(path - corner, axis=1)) < 0.15
    assert sr.leg == 4 and sr.angle == pytest.approx(2 * math.pi)  # heading East again


def tick(sr: search.Search, snr: float, reading: float, heading: float = 0.0):
    """One tick of 0.1 s at the origin with signal/noise `snr` and mean reading `reading`."""
    return sr.update(np.float64(snr), True, np.zeros(2), 1.0, np.float64(heading), 0.1,
                     np.float64(reading))


def test_the_search_starts_at_once_in_a_faint_plume_but_not_on_a_short_dip():
    sr = search.Search(speed=1.0, k_gamma=1.0, scale=10.0)
    active, _, started = tick(sr, 0.5, 0.0, 0.3)
    assert active and started
    # detected: seeking; then a dip shorter than `after` (2 l / u = 20 s) does not search
    for _ in range(50):
        active, _, _ = tick(sr, 5.0, 1.0)  # in the plume: the readings rose
        assert not active
    for _ in range(150):  # 15 s untrusted, the readings back at the background
        active, _, _ = tick(sr, 1.0, 0.0)
        assert not active
    for _ in range(60):  # 6 s more: over 20 s in all
        active, direction, _ = tick(sr, 1.0, 0.0, 1.0)
    assert active and direction == pytest.approx([math.cos(1.0), math.sin(1.0)])
    # between the thresholds (2 <= snr < 4) a search goes on; above 4 it ends
    assert tick(sr, 3.0, 0.0)[0]
    assert not tick(sr, 4.0, 0.0)[0]


def test_no_search_at_the_source():
    """The gradient vanishes at the peak and stays untrusted there, but the readings are the
    highest the swarm had with a gradient detected: it orbits, and never searches."""
    sr = search.Search(speed=1.0, k_gamma=1.0, scale=10.0)
    for reading in np.linspace(0.0, 1.0, 300):  # 30 s seeking up the plume
        assert not tick(sr, 8.0, reading)[0]
    for _ in range(1000):  # 100 s at the peak, untrusted
        assert not tick(sr, 1.0, 1.0)[0]
    for _ in range(400):  # blown out of the plume: the readings fall to the background
        active, _, _ = tick(sr, 1.0, 0.0)
    assert active


def test_plain_guidance_is_the_papers_law():
    rng = np.random.default_rng(3)
    field = GaussianField.isotropic(1.0, (0.0, 0.0), 10.0)
    pos = rng.normal(5.0, 2.0, (7, 5, 2))
    values = field.value(pos)
    heads = rng.uniform(-np.pi, np.pi, (7, 5))
    l_hat, m_d, valid, _, _ = seeking.step_command(pos, heads, values, 1.0)
    for cfg in (GuidanceConfig(), GuidanceConfig(filter="kalman", hessian=0.01, scale=10.0)):
        g = Guidance(cfg, (7,)).step(pos, values, l_hat, 0.1, np.tile([1.0, 0.0], (7, 1)))
        np.testing.assert_allclose(g.m_d, m_d)
        np.testing.assert_array_equal(g.valid, valid)
        assert not g.searching.any()


def test_guidance_searches_on_noise_and_seeks_on_a_gradient():
    """One swarm far out in a faint Gaussian with noisy readings searches; near the source
    the gradient stands out and it seeks up the gradient."""
    field = GaussianField.isotropic(1.0, (0.0, 0.0), 10.0)
    rng = np.random.default_rng(4)
    shape = np.array([[1.5, 0.0], [0.0, 1.5], [-1.5, 0.0], [0.0, -1.5], [1.0, 1.0]])
    for where, searching in (((80.0, 0.0), True), ((12.0, 0.0), False)):
        cfg = GuidanceConfig(noise_std=0.01, filter="kalman", search="square",
                             hessian=field.hessian_bound, scale=10.0)
        g, pos = Guidance(cfg), np.asarray(where) + shape
        for _ in range(100):
            values = field.value(pos) + rng.normal(0.0, 0.01, 5)
            step = g.step(pos, values, seeking.ascending_direction(pos, values), 0.1,
                          np.array([0.0, 1.0]))
        assert bool(step.searching) is searching
        if not searching:
            assert step.m_d @ np.array([-1.0, 0.0]) > 0.95  # toward the source


def test_length_scales():
    assert length_scale(GaussianField.isotropic(1.0, (0, 0), 30.0)) == pytest.approx(30.0)
    narrow = GaussianField(1.0, (0, 0), ((400.0, 0.0), (0.0, 25.0)))
    assert length_scale(narrow) == pytest.approx(5.0)
    both = GaussianSumField((GaussianField.isotropic(1.0, (0, 0), 30.0), narrow))
    assert length_scale(both) == pytest.approx(5.0)
    bowl = QuadraticField(100.0, (0.0, 0.0), ((1.0, 0.0), (0.0, 1.0)))
    assert length_scale(bowl) == pytest.approx(math.sqrt(100.0 / 2.0))


def test_the_arc_is_exact():
    pos, alpha = np.array([[[1.0, 2.0]]]), np.array([[0.3]])
    for omega in (0.0, 1e-9, 0.7, -2.0):
        w = np.array([[omega]])
        p, a = arc(pos, alpha, w, 3.0, 0.5)
        q, b = pos.copy(), alpha.copy()
        for _ in range(20000):  # the same arc in tiny midpoint steps
            q = q + 3.0 * 0.5 / 20000 * np.stack([np.cos(b + 0.5 * w * 0.5 / 20000),
                                                  np.sin(b + 0.5 * w * 0.5 / 20000)], -1)
            b = b + w * 0.5 / 20000
        np.testing.assert_allclose(p, q, atol=1e-9)
        np.testing.assert_allclose(a, b)


def test_a_planar_field_filters_without_end():
    """H = 0 (a plane: the gradient never changes) is a valid field: no process noise, so the
    filter averages ever longer instead of failing."""
    from fleet.core.fields import GridField

    plane = GridField(np.tile(np.arange(11.0), (11, 1)), (0.0, 100.0, 0.0, 100.0))
    assert plane.hessian_bound == 0.0
    filt = robust.LhatFilter(plane.hessian_bound, 1.0)
    for _ in range(3):
        filt.update(np.array([1.0, 0.0]), 0.01, 0.1)
    assert filt.variance < 0.01 / 2.5


def test_the_filters_noise_is_that_of_the_crosswind_fit_in_the_wind_it_is_given():
    """Gradient "crosswind": the filter's first variance is the measurement noise of the L_hat
    the controller formed, sigma_noise sqrt(sum |a_i|^2) with the crosswind fit's weights in
    the tick's wind; without a wind the weights, and so the noise, are eq. 4's; and the
    station's controller passes its tick's wind to the guidance."""
    from fleet.core.controller import ControllerConfig, SwarmController

    rng = np.random.default_rng(9)
    positions = rng.normal(size=(6, 2)) * 40.0
    values = rng.normal(size=6)
    wind = np.array([-4.0, -3.0])
    cfg = GuidanceConfig(noise_std=0.05, filter="kalman", hessian=1e-4, scale=100.0,
                         speed=15.0, k_gamma=0.5, gradient="crosswind")
    noise = {}
    for name, w in (("wind", wind), ("none", None)):
        l_hat = seeking.ascending_direction(positions, values, gradient="crosswind", wind=w)
        step = Guidance(cfg).step(positions, values, l_hat, 0.1, np.array([1.0, 0.0]), w)
        noise[name] = float(step.noise)
        assert noise[name] == pytest.approx(
            float(feedforward.noise_level(0.05, positions, "crosswind", w)), rel=1e-12)
    assert noise["none"] == pytest.approx(float(feedforward.noise_level(0.05, positions)),
                                          rel=1e-12)
    assert abs(noise["wind"] - noise["none"]) > 1e-3 * noise["none"]
    ctl = SwarmController(ControllerConfig(k_gamma=0.5, guidance=cfg, noise_std=0.05,
                                           gradient="crosswind"))
    ctl.tick(0.0, 0.0, np.arange(1, 7), positions, np.zeros(6), np.zeros(6), values, wind)
    assert ctl._noise == pytest.approx(noise["wind"], rel=1e-12)
