"""The swarm controller: the paper's law per tick, vehicles leaving and joining, edge cases."""

import numpy as np

from fleet.core import seeking
from fleet.core.controller import ControllerConfig, SwarmController
from fleet.core.fields import GaussianField

FIELD = GaussianField.isotropic(1.0, (500.0, 0.0), 300.0)


def controller(**kw):
    cfg = dict(k_gamma=0.5, max_rate=0.6, source=(500.0, 0.0), epsilon=50.0, hold=5.0)
    cfg.update(kw)
    return SwarmController(ControllerConfig(**cfg), FIELD)


def ring(n, centre=(0.0, 0.0), radius=40.0):
    t = 2 * np.pi * np.arange(n) / n + 0.3
    return np.asarray(centre) + radius * np.stack([np.cos(t), np.sin(t)], -1)


def tick(ctl, t, ids, pos, headings):
    return ctl.tick(t, t, np.asarray(ids), pos, headings, np.zeros(len(ids)), FIELD.value(pos))


def test_tick_applies_the_control_law_and_turns_toward_the_source():
    ctl = controller()
    pos = ring(5)
    north = np.full(5, np.pi / 2)
    frame, events = tick(ctl, 0.0, [1, 2, 3, 4, 5], pos, north)
    # The source is due East: m_d points East, a vehicle heading North turns clockwise.
    np.testing.assert_allclose(frame.m_d, [1.0, 0.0], atol=0.05)
    assert np.all(frame.omega < 0) and np.all(np.abs(frame.omega) <= 0.6)
    l_hat, m_d, _, delta, omega = seeking.step_command(pos, north, FIELD.value(pos), 0.5, 0.6)
    np.testing.assert_allclose(frame.omega, omega)
    assert frame.distance_to_source == np.linalg.norm(pos.mean(0) - [500, 0])
    assert events == []


def test_vehicles_leave_and_join_the_sums_at_the_next_tick():
    ctl = controller()
    pos, hdg = ring(6), np.zeros(6)
    ids = np.arange(1, 7)
    full, _ = tick(ctl, 0.0, ids, pos, hdg)
    keep = np.array([0, 1, 2, 4])
    fewer, _ = tick(ctl, 0.1, ids[keep], pos[keep], hdg[keep])
    expected = seeking.ascending_direction(pos[keep], FIELD.value(pos[keep]))
    np.testing.assert_allclose(fewer.l_hat, expected)
    assert list(fewer.ids) == [1, 2, 3, 5] and len(fewer.omega) == 4
    again, _ = tick(ctl, 0.2, ids, pos, hdg)
    np.testing.assert_allclose(again.l_hat, full.l_hat)


def test_too_few_vehicles_hold_the_last_direction_and_report_it():
    ctl = controller()
    pos, hdg = ring(4), np.zeros(4)
    first, _ = tick(ctl, 0.0, [1, 2, 3, 4], pos, hdg)
    two, events = tick(ctl, 0.1, [1, 2], pos[:2], hdg[:2])
    assert [e.level for e in events] == ["warn"] and "too few" in events[0].text
    np.testing.assert_allclose(two.m_d, first.m_d)
    assert not two.m_d_valid and np.all(np.isfinite(two.omega))
    none, _ = tick(ctl, 0.2, [], np.zeros((0, 2)), np.zeros(0))
    assert none.omega.shape == (0,) and np.allclose(none.m_d, first.m_d)
    _, events = tick(ctl, 0.3, [1, 2, 3, 4], pos, hdg)
    assert any("seeking" in e.text for e in events)


def test_symmetric_readings_keep_the_previous_direction():
    ctl = controller()
    first, _ = tick(ctl, 0.0, [1, 2, 3, 4], ring(4), np.zeros(4))
    centred = ring(4, centre=(500.0, 0.0))  # symmetric about the source: L_hat = 0
    frame, events = tick(ctl, 0.1, [1, 2, 3, 4], centred, np.zeros(4))
    assert not frame.m_d_valid and np.allclose(frame.m_d, first.m_d)
    assert any("L_hat" in e.text for e in events)


def test_degenerate_geometry_is_reported_once_with_hysteresis():
    ctl = controller(degenerate_below=0.05)
    line = np.stack([np.linspace(-100, 100, 5), np.zeros(5)], -1)
    _, events = tick(ctl, 0.0, [1, 2, 3, 4, 5], line, np.zeros(5))
    assert any("nearly degenerate" in e.text for e in events)
    slightly = line + np.array([[0, 0], [0, 8.0], [0, -8.0], [0, 8.0], [0, 0]])
    frame, events = tick(ctl, 0.1, [1, 2, 3, 4, 5], slightly, np.zeros(5))
    assert 0.05 < frame.degeneracy < 0.075 and events == []  # inside the hysteresis band
    _, events = tick(ctl, 0.2, [1, 2, 3, 4, 5], ring(5), np.zeros(5))
    assert any("non-degenerate again" in e.text for e in events)


def test_arrival_and_hold():
    ctl = controller(epsilon=50.0, hold=1.0)
    far, near = ring(5), ring(5, centre=(480.0, 0.0))
    tick(ctl, 0.0, [1, 2, 3, 4, 5], far, np.zeros(5))
    _, events = tick(ctl, 10.0, [1, 2, 3, 4, 5], near, np.zeros(5))
    assert ctl.arrived_at == 10.0 and "within epsilon" in events[0].text
    tick(ctl, 10.5, [1, 2, 3, 4, 5], near, np.zeros(5))
    assert not ctl.holding_done
    tick(ctl, 10.8, [1, 2, 3, 4, 5], far, np.zeros(5))  # left again: the hold restarts
    tick(ctl, 11.2, [1, 2, 3, 4, 5], near, np.zeros(5))
    assert not ctl.holding_done
    tick(ctl, 12.3, [1, 2, 3, 4, 5], near, np.zeros(5))
    assert ctl.holding_done and ctl.arrived_at == 10.0


def test_a_tick_fits_the_curvature_across_the_wind_it_is_given():
    """gradient "crosswind": each tick's L_hat is the law's with the wind the station gives the
    tick (its estimate), and eq. 4 when it has none yet (NaN); the filter's noise in the same
    wind is tests/test_robust.py's."""
    rng = np.random.default_rng(6)
    pos = rng.normal(size=(6, 2)) * 40.0
    headings = rng.uniform(-np.pi, np.pi, 6)
    values = FIELD.value(pos)
    for wind in (np.array([-4.0, -3.0]), np.full(2, np.nan)):
        ctl = controller(gradient="crosswind")
        frame, _ = ctl.tick(0.0, 0.0, np.arange(1, 7), pos, headings, np.zeros(6), values, wind)
        want = seeking.step_command(pos, headings, values, 0.5, 0.6, gradient="crosswind",
                                    wind=wind)
        np.testing.assert_allclose(frame.l_hat, want[0], rtol=1e-12)
        np.testing.assert_allclose(frame.omega, want[4], rtol=1e-12)
    paper = seeking.step_command(pos, headings, values, 0.5, 0.6)
    np.testing.assert_allclose(frame.l_hat, paper[0], rtol=1e-12)  # NaN: no axis yet
    windy = seeking.step_command(pos, headings, values, 0.5, 0.6, gradient="crosswind",
                                 wind=np.array([-4.0, -3.0]))
    assert not np.allclose(windy[0], paper[0], rtol=1e-6)
