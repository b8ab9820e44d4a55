"""A recording of a large swarm (fleet.record): bands in place of a line per vehicle, the
centroid's track and the spread D, aircraft alive per network, trails that shorten with N."""

from __future__ import annotations

import numpy as np
import pytest

from fleet.mission.check import parse_mission
from fleet.mission.layers import recorder_config
from fleet.record import blueprint as bp
from fleet.record import scene
from fleet.record.config import RecorderConfig
from fleet.record.recorder import Recorder
from fleet.record.rrd import RrdRecording
from fleet.records import ControlFrame, LinkFrame

N = 40
NETWORKS = (("net1", 0, 25), ("net2", 25, 15))


def frame(k: int, n: int = N) -> ControlFrame:
    ids = np.arange(1, n + 1)
    t = 0.1 * k
    positions = np.stack([np.cos(ids) * ids, np.sin(ids) * ids], axis=-1) + [t, 0.0]
    return ControlFrame(
        t_vehicle=t, t_wall=t, ids=ids, positions=positions, headings=np.zeros(n),
        altitudes=np.full(n, 100.0), values=np.zeros(n), centroid=positions.mean(axis=0),
        l_hat=np.array([0.1, 0.0]), m_d=np.array([1.0, 0.0]), m_d_valid=True,
        delta=np.linspace(-1.0, 1.0, n) + 0.01 * k, omega=-0.5 * np.linspace(-1.0, 1.0, n),
        sigma_centroid=0.5, distance_to_source=100.0, degeneracy=0.8,
    )


def test_band_spread_and_network_counts_are_plain_numpy():
    np.testing.assert_allclose(scene.band([np.nan, 0.0, 1.0, 2.0, 3.0, 4.0]),
                               np.percentile([0, 1, 2, 3, 4], [10, 50, 90]))
    assert np.isnan(scene.band([np.nan])).all()
    assert scene.spread([[0.0, 0.0], [3.0, 4.0]], [0.0, 0.0]) == pytest.approx(5.0)
    counts = scene.alive_per_network([1, 2, 26, 30], [True, False, True, True], NETWORKS)
    assert counts.tolist() == [1.0, 2.0]


def test_a_large_swarm_is_recorded_as_bands_a_track_a_spread_and_networks(tmp_path):
    path = tmp_path / "big.rrd"
    config = RecorderConfig(vehicles=N, networks=NETWORKS)
    with Recorder(path, config, recording_name="big") as rec:
        for k in range(20):
            rec.log_frame(frame(k))
        ids = np.arange(1, N + 1)
        rec.log_links(LinkFrame(2.0, ids, ids != 30, ("GUIDED",) * N, np.ones(N, bool)))
    got = RrdRecording(path)
    assert {bp.DELTA_BAND, bp.OMEGA_BAND, bp.CENTROID_TRACK, bp.SPREAD,
            bp.ALIVE_BY_NETWORK} <= got.entities
    _, band = got.scalars(bp.DELTA_BAND)
    assert band.shape == (20, 3)
    np.testing.assert_allclose(band[0], scene.band(frame(0).delta), rtol=1e-12)
    assert np.all(band[:, 0] < band[:, 1]) and np.all(band[:, 1] < band[:, 2])
    _, half = got.component(bp.SPREAD, "Ellipses2D:half_sizes")
    f0 = frame(0)
    assert half[0][0][0] == pytest.approx(scene.spread(f0.positions, f0.centroid), rel=1e-6)
    _, alive = got.scalars(bp.ALIVE_BY_NETWORK)
    assert alive[-1].tolist() == [25.0, 14.0]  # fleet id 30, on net2, is lost
    # Each vehicle's own series is still there, one tab away from the band.
    assert len(got.series_names(bp.DELTA)) == N


def test_a_small_swarm_keeps_a_line_per_vehicle_and_no_bands(tmp_path):
    path = tmp_path / "small.rrd"
    with Recorder(path, RecorderConfig(vehicles=5), recording_name="small") as rec:
        for k in range(5):
            rec.log_frame(frame(k, n=5))
    assert not {bp.DELTA_BAND, bp.SPREAD} & RrdRecording(path).entities


def test_trails_shorten_as_the_swarm_grows():
    text = '''
name = "t"
[field]
kind = "gaussian"
[run]
duration = 400.0
[swarm]
count = {n}
[vehicles]
altitude_step = 0.1
'''
    lengths = {n: recorder_config(parse_mission(text.format(n=n))).trail_seconds
               for n in (5, 12, 100, 1000)}
    assert lengths[5] == lengths[12] == 400.0
    assert lengths[100] == pytest.approx(48.0) and lengths[1000] == 10.0
    big = recorder_config(parse_mission(text.format(n=1000)))
    assert big.banded and [n for n, _, _ in big.networks] == ["net1", "net2", "net3", "net4"]


def test_heading_arrows_shorten_with_a_large_swarm():
    extent = (0.0, 1000.0, 0.0, 500.0)
    assert scene.arrow_length(extent) == scene.arrow_length(extent, 12) == pytest.approx(60.0)
    assert scene.arrow_length(extent, 1200) == pytest.approx(6.0)


def test_the_alive_counts_follow_the_networks_a_mission_names():
    text = '''
name = "two"
[field]
kind = "gaussian"
[swarm]
count = 300
[vehicles]
kind = "endpoints"
[[vehicles.networks]]
name = "north"
id_offset = 0
endpoints = ["udpin:0.0.0.0:14550"]
[[vehicles.networks]]
name = "south"
id_offset = 255
endpoints = ["udpin:0.0.0.0:14650"]
'''
    config = recorder_config(parse_mission(text))
    assert config.networks == (("north", 0, 254), ("south", 255, 254))


def test_a_live_tick_of_a_large_swarm_is_a_few_rerun_calls_and_every_row_reaches_the_file(
    tmp_path, monkeypatch
):
    path = tmp_path / "live.rrd"
    with Recorder(path, RecorderConfig(vehicles=N, networks=NETWORKS),
                  recording_name="live") as rec:
        rec.log_frame(frame(0))  # the first frame also names the vehicles' series
        calls = []
        stream = rec._stream
        for name in ("log", "send_columns"):
            method = getattr(stream, name)
            monkeypatch.setattr(stream, name, lambda *a, _m=method, _n=name, **k: (
                calls.append(_n), _m(*a, **k))[1])
        for k in range(1, 41):
            before = len(calls)
            rec.log_frame(frame(k))
            # the map's seven entities at once, and one plot's held rows in turn
            assert calls[before:].count("log") <= 7
            assert calls[before:].count("send_columns") <= 1
    got = RrdRecording(path)
    for entity in (bp.DISTANCE, bp.DELTA, bp.OMEGA, bp.DELTA_BAND, bp.VEHICLES):
        component = "Points2D:positions" if entity == bp.VEHICLES else "Scalars:scalars"
        times, rows = got.component(entity, component, bp.VEHICLE_TIME)
        assert len(times) == 41, entity
    times, _ = got.component(bp.DISTANCE, "Scalars:scalars", bp.VEHICLE_TIME)
    np.testing.assert_allclose(np.sort(times), 0.1 * np.arange(41), atol=1e-9)
