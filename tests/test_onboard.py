"""The controller under consensus (fleet.core.onboard): each vehicle turns toward its own m_d^i,
the station's and replay's one implementation. Pure math, no I/O."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleet.core.consensus import CommsConfig
from fleet.core.controller import ControllerConfig, SwarmController
from fleet.core.fields import GaussianField
from fleet.core.onboard import OnboardStats, OwnDirections
from fleet.records import EventKind


def _gaussian(centre, std):
    return GaussianField(centre=centre, covariance=((std**2, 0.0), (0.0, std**2)))


FIELD = _gaussian((60.0, 40.0), 40.0)


def _swarm(n=8, seed=3, spread=10.0, offset=(0.0, 0.0)):
    rng = np.random.default_rng(seed)
    positions = rng.normal(0.0, spread, (n, 2)) + np.asarray(offset)
    headings = rng.uniform(-math.pi, math.pi, n)
    return positions, headings


def _controller(comms: CommsConfig | None, seed: int = 7) -> SwarmController:
    return SwarmController(ControllerConfig(k_gamma=0.5, comms=comms, comms_seed=seed), FIELD)


def _tick(ctl, positions, headings, t=0.0, ids=None):
    n = len(positions)
    ids = np.arange(1, n + 1) if ids is None else ids
    return ctl.tick(t, t, ids, positions, headings, np.full(n, 100.0),
                    FIELD.value(positions))


def test_all_to_all_with_fifty_rounds_each_vehicle_flies_the_central_direction():
    positions, headings = _swarm()
    central, _ = _tick(_controller(None), positions, headings)
    frame, _ = _tick(_controller(CommsConfig(model="all", rounds=50)), positions, headings)
    cos = np.clip(frame.own_m_d @ central.m_d, -1.0, 1.0)
    assert np.degrees(np.arccos(cos)).max() < 1.0
    assert np.degrees(frame.worst_angle) < 1.0
    # each turn is the vehicle's own: omega_i = -k_gamma delta_i against its own m_d^i
    own_theta = np.arctan2(frame.own_m_d[:, 1], frame.own_m_d[:, 0])
    expected = -0.5 * np.angle(np.exp(1j * (headings - own_theta)))
    np.testing.assert_allclose(frame.omega, expected, atol=1e-9)
    np.testing.assert_allclose(frame.omega, central.omega, atol=0.5 * math.radians(1.0))
    assert frame.comms_parts == 1 and len(frame.comms_edges) == 8 * 7 // 2


def test_few_rounds_on_a_sparse_graph_leave_each_vehicle_its_own_direction():
    positions, headings = _swarm(n=12, spread=20.0)
    comms = CommsConfig(model="knn", k=2, rounds=1, warm=False)
    frame, _ = _tick(_controller(comms), positions, headings)
    central, _ = _tick(_controller(None), positions, headings)
    assert frame.worst_angle > math.radians(5.0)  # one round: far from the central m_d
    assert not np.allclose(frame.omega, central.omega, atol=1e-3)


def test_the_same_ticks_with_lost_messages_give_the_same_turns_twice():
    comms = CommsConfig(model="range", range=25.0, rounds=10, loss=0.3)
    runs = []
    for _ in range(2):
        ctl, omegas = _controller(comms, seed=11), []
        positions, headings = _swarm(n=10)
        for k in range(20):
            frame, _ = _tick(ctl, positions + 0.5 * k, headings, t=0.1 * k)
            omegas.append(frame.omega)
        runs.append(np.array(omegas))
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=1e-12)
    other = _controller(comms, seed=12)
    positions, headings = _swarm(n=10)
    frames = [_tick(other, positions + 0.5 * k, headings, t=0.1 * k)[0].omega
              for k in range(20)]
    assert not np.allclose(np.array(frames), runs[0], atol=1e-6)  # the seed draws the losses


def test_a_split_graph_is_reported_and_each_part_seeks_up_its_own_gradient():
    a = np.linspace(0.0, 2 * math.pi, 6, endpoint=False)
    ring = 10.0 * np.stack([np.cos(a), np.sin(a)], axis=1)  # isotropic: L_hat along the gradient
    left, right = ring + [-200.0, 0.0], ring + [200.0, 0.0]
    positions, headings = np.vstack([left, right]), np.zeros(12)
    field = _gaussian((0.0, 300.0), 300.0)
    ctl = SwarmController(ControllerConfig(
        k_gamma=0.5, comms=CommsConfig(model="range", range=50.0, rounds=40)), field)
    ids = np.arange(1, 13)
    frame, events = ctl.tick(0.0, 0.0, ids, positions, headings, np.zeros(12),
                             field.value(positions))
    assert frame.comms_parts == 2
    split = [e for e in events if e.kind is EventKind.COMMS]
    assert len(split) == 1 and split[0].level == "warn" and "2 parts" in split[0].text
    # each part seeks on its own: its vehicles agree on what the central law gives that part
    for part in (slice(0, 6), slice(6, 12)):
        alone, _ = SwarmController(ControllerConfig(k_gamma=0.5), field).tick(
            0.0, 0.0, ids[part], positions[part], headings[part], np.zeros(6),
            field.value(positions[part]))
        cos = np.clip(frame.own_m_d[part] @ alone.m_d, -1.0, 1.0)
        assert np.degrees(np.arccos(cos)).max() < 1.0
        uphill = field.gradient(positions[part].mean(axis=0))
        assert alone.m_d @ uphill / np.linalg.norm(uphill) > math.cos(math.radians(2.0))
    assert frame.own_m_d[0] @ frame.own_m_d[6] < math.cos(math.radians(30.0))
    # together again: one swarm, said once
    together = np.vstack([left + [190.0, 0.0], right - [190.0, 0.0]])
    frame, events = ctl.tick(0.1, 0.1, ids, together, headings, np.zeros(12),
                             field.value(together))
    joined = [e for e in events if e.kind is EventKind.COMMS]
    assert frame.comms_parts == 1 and len(joined) == 1 and joined[0].level == "info"


def test_another_set_of_vehicles_begins_the_estimates_afresh():
    comms = CommsConfig(model="range", range=15.0, rounds=3)
    positions, headings = _swarm(n=8)
    warm = _controller(comms)
    _tick(warm, positions, headings)
    moved = positions + 1.0
    swapped = np.array([1, 2, 3, 4, 5, 6, 7, 9])  # vehicle 8 left, 9 joined in its slot
    got, _ = _tick(warm, moved, headings, t=0.1, ids=swapped)
    fresh, _ = _tick(_controller(comms), moved, headings, t=0.1, ids=swapped)
    np.testing.assert_allclose(got.own_m_d, fresh.own_m_d, atol=1e-12)
    again = _controller(comms)
    _tick(again, positions, headings)
    same, _ = _tick(again, moved, headings, t=0.1)  # the same vehicles: warm-started
    assert not np.allclose(same.own_m_d, fresh.own_m_d, atol=1e-9)


def test_under_three_vehicles_the_law_holds_the_direction_as_the_central_law_does():
    positions, headings = _swarm(n=2)
    ctl = _controller(CommsConfig())
    frame, _ = _tick(ctl, positions, headings)
    assert frame.own_m_d is None
    central, _ = _tick(_controller(None), positions, headings)
    np.testing.assert_allclose(frame.omega, central.omega, atol=1e-12)


def test_consensus_takes_no_guidance_or_feed_forward():
    with pytest.raises(ValueError, match="no guidance"):
        ControllerConfig(k_gamma=0.5, comms=CommsConfig(), feed_forward="estimate")


def test_a_vehicle_without_a_direction_yet_flies_straight_on():
    own = OwnDirections(CommsConfig(model="range", range=1.0, rounds=1))
    positions = np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 100.0]])
    step = own.step(np.array([1, 2, 3]), positions, np.zeros(3), np.ones(3), None)
    assert step.parts == 3 and np.isnan(step.m_d).all()  # alone: no offset, no direction
    np.testing.assert_array_equal(step.delta, 0.0)
    assert math.isnan(step.worst_angle)


def test_the_run_statistics_leave_out_the_first_second():
    stats = OnboardStats(settle=1.0)
    for t, angle, parts in ((0.5, 1.0, 1), (1.0, 0.01, 2), (1.5, 0.02, 1), (2.0, math.nan, 1)):
        stats.add(t, angle, parts)
    out = stats.as_dict()
    assert out["ticks"] == 4 and out["split_fraction"] == pytest.approx(0.25)
    assert out["worst_angle_deg"]["max"] == pytest.approx(math.degrees(0.02))
    assert OnboardStats().as_dict() == {}


def test_a_recording_shows_the_graph_each_vehicle_s_own_direction_and_the_worst_angle(
        tmp_path):
    from dataclasses import replace

    from fleet.record import blueprint as bp
    from fleet.record.config import RecorderConfig
    from fleet.record.recorder import Recorder
    from fleet.record.rrd import RrdRecording

    positions, headings = _swarm(n=6, spread=20.0)
    ctl = _controller(CommsConfig(model="range", range=30.0, rounds=5))
    path = tmp_path / "consensus.rrd"
    with Recorder(path, RecorderConfig(vehicles=6, consensus=True),
                  recording_name="consensus") as rec:
        for k in range(12):  # 1.1 s at 10 Hz: the graph is drawn at 0, 0.5 and 1.0 s
            frame, _ = _tick(ctl, positions + k, headings, t=0.1 * k)
            rec.log_frame(replace(frame, t_wall=0.1 * k))
    rrd = RrdRecording(path)
    times, strips = rrd.component(bp.COMMS_GRAPH, "LineStrips2D:strips")
    np.testing.assert_allclose(times, [0.0, 0.5, 1.0], atol=1e-9)
    assert [len(s) for s in strips] == [len(frame.comms_edges)] * 3
    times, arrows = rrd.component(bp.OWN_M_D, "Arrows2D:vectors")
    assert len(times) == 12 and all(len(a) == 6 for a in arrows)
    # drawn North up, along each vehicle's own m_d; none for one that has none yet
    v = np.asarray(arrows[-1], dtype=float) * [1.0, -1.0]
    pointing = np.isfinite(frame.own_m_d[:, 0])
    assert 3 <= pointing.sum() < 6  # a 30 m range leaves someone alone
    v, own = v[pointing], frame.own_m_d[pointing]
    cos = np.einsum("ni,ni->n", v / np.linalg.norm(v, axis=1)[:, None], own)
    np.testing.assert_allclose(cos, 1.0, atol=1e-5)
    np.testing.assert_array_equal(np.asarray(arrows[-1])[~pointing], 0.0)
    _, worst = rrd.scalars(bp.WORST_ANGLE)
    np.testing.assert_allclose(worst[-1], np.degrees(frame.worst_angle), rtol=1e-6)


def test_a_vehicle_cut_off_keeps_its_direction_when_another_is_lost():
    # Another set of vehicles begins the estimates afresh, and alone a vehicle has no estimate
    # of its own: it once lost the direction it held and flew straight on, off the map.
    comms = CommsConfig(model="range", range=60.0, rounds=20)
    own = OwnDirections(comms)
    positions, headings = _swarm(n=6, spread=10.0)
    ids = np.arange(1, 7)
    for _ in range(3):
        held = own.step(ids, positions, headings, FIELD.value(positions), None).m_d.copy()
    assert np.isfinite(held).all()
    apart = positions.copy()
    apart[5] += [300.0, -200.0]  # vehicle 6 out of range
    step = own.step(ids, apart, headings, FIELD.value(apart), None)
    assert step.parts == 2
    np.testing.assert_allclose(step.m_d[5], held[5], atol=1e-12)
    when_lost = step.m_d.copy()
    keep = np.array([0, 2, 3, 4, 5])  # and vehicle 2 is lost
    step = own.step(ids[keep], apart[keep], headings[keep], FIELD.value(apart[keep]), None)
    np.testing.assert_allclose(step.m_d[4], held[5], atol=1e-12)
    assert np.isfinite(step.m_d).all() and step.delta[4] != 0.0
    # vehicle 2 back, far from the others: it holds the direction it had when it was lost
    back = apart.copy()
    back[1] += [-250.0, 300.0]
    step = own.step(ids, back, headings, FIELD.value(back), None)
    assert step.parts == 3
    np.testing.assert_allclose(step.m_d[[1, 5]], when_lost[[1, 5]], atol=1e-12)


def test_a_large_swarm_gives_its_edges_from_the_edge_list_as_a_small_one_would():
    from fleet.core.consensus import graph
    from fleet.core.sparse_rounds import SPARSE_FROM
    n = SPARSE_FROM + 30
    positions, headings = _swarm(n=n, spread=120.0)
    comms = CommsConfig(model="range", range=40.0, rounds=5)
    step = OwnDirections(comms).step(np.arange(1, n + 1), positions, headings,
                                     FIELD.value(positions), None)
    heard = graph(positions[None], np.ones((1, n), dtype=bool), comms)[0]
    expected = np.stack(np.nonzero(np.triu(heard, 1)), axis=1)
    assert len(expected) > n
    np.testing.assert_array_equal(np.unique(step.edges, axis=0), expected)
