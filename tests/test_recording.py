"""The Rerun recording: what the station logs comes back out of the .rrd, North up, crash-safe."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from fleet.core.fields import GaussianField
from fleet.errors import FleetError
from fleet.record import blueprint as bp
from fleet.record import viewer as view
from fleet.record.config import RecorderConfig
from fleet.record.heatmap import heatmap
from fleet.record.recorder import Recorder
from fleet.record.rrd import RrdRecording, read_points, read_scalars
from fleet.records import ControlFrame, Event, EventKind, LinkFrame

REPO = Path(__file__).resolve().parents[1]
SOURCE = (80.0, 60.0)
EXTENT = (-200.0, 200.0, -150.0, 150.0)


def swarm_frame(k: int, ids=(1, 2, 3, 4, 5)) -> ControlFrame:
    """Tick k (0.1 s of vehicle time, 0.05 s wall) of a circle of vehicles drifting north-east."""
    t = 0.1 * k
    ids = np.asarray(ids)
    angle = 2 * np.pi * ids / 5 + 0.05 * t
    centre = np.array([-100.0 + 5 * t, -80.0 + 4 * t])
    positions = centre + 30 * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    return ControlFrame(
        t_vehicle=t,
        t_wall=t / 2,
        ids=ids,
        positions=positions,
        headings=angle + np.pi / 2,
        altitudes=np.full(len(ids), 50.0),
        values=np.zeros(len(ids)),
        centroid=positions.mean(axis=0),
        l_hat=np.array([0.03, 0.04]),
        m_d=np.array([0.6, 0.8]),
        m_d_valid=k % 7 != 0,
        delta=0.01 * ids + t,
        omega=-0.02 * ids,
        sigma_centroid=0.5,
        distance_to_source=float(np.hypot(*(centre - SOURCE))),
        degeneracy=0.7,
    )


def frames_with_dropout() -> list[ControlFrame]:
    """40 ticks; vehicle 3 misses ticks 10-19, vehicle 6 joins at tick 30."""
    out = []
    for k in range(40):
        ids = [1, 2, 4, 5] if 10 <= k < 20 else [1, 2, 3, 4, 5]
        if k >= 30:
            ids = [*ids, 6]
        out.append(swarm_frame(k, ids))
    return out


def record_session(path: Path, frames: list[ControlFrame], **options) -> None:
    """The station's sequence of calls: frames, link states every 10th tick, two events."""
    field = GaussianField.isotropic(peak=1.0, centre=SOURCE, std=60.0)
    config = RecorderConfig(field=field, extent=EXTENT, source=SOURCE, epsilon=10.0)
    with Recorder(path, config, recording_name="test", **options) as rec:
        for k, frame in enumerate(frames):
            rec.log_frame(frame)
            if k % 10 == 0:
                alive = np.array([True, True, not 10 <= k < 20, True, True])
                rec.log_links(
                    LinkFrame(t_vehicle=frame.t_vehicle, ids=np.arange(1, 6), alive=alive)
                )
        rec.log_event(Event(1.0, EventKind.LOST, "warn", "link lost", vehicle=3))
        rec.log_event(Event(3.0, EventKind.JOINED, "info", "joined", vehicle=6))


@pytest.fixture(params=[False, True], ids=["live", "batched"])
def recording(tmp_path: Path, request) -> tuple[Path, list[ControlFrame]]:
    frames = frames_with_dropout()
    path = tmp_path / "session.rrd"
    record_session(path, frames, batch=request.param, batch_frames=16)
    return path, frames


def test_recording_has_every_entity_and_a_blueprint(recording):
    path, _ = recording
    rec = RrdRecording(path)
    expected = {
        bp.FIELD, bp.SOURCE, bp.SOURCE_EPSILON, bp.VEHICLES, bp.TRAILS, bp.HEADINGS,
        bp.CENTROID, bp.M_D, bp.DISTANCE, bp.SIGMA_CENTROID, bp.L_HAT_NORM, bp.DEGENERACY,
        bp.DELTA, bp.OMEGA, bp.ALIVE, bp.EVENTS, bp.FEED_FORWARD,
    }  # fmt: skip
    assert expected <= rec.entities
    assert rec.blueprint_count == 1
    assert rec.complete


def test_one_row_per_frame_on_both_timelines(recording):
    path, frames = recording
    times, _ = read_points(path)
    np.testing.assert_allclose(times, [f.t_vehicle for f in frames])
    wall, _ = read_points(path, timeline=bp.WALL_TIME)
    np.testing.assert_allclose(wall, [f.t_wall for f in frames])
    times, distance = read_scalars(path, bp.DISTANCE)
    assert len(times) == len(frames)
    np.testing.assert_allclose(distance[:, 0], [f.distance_to_source for f in frames])


def test_positions_and_ids_round_trip_to_enu(recording):
    path, frames = recording
    rec = RrdRecording(path)
    _, positions = rec.points(bp.VEHICLES)
    _, ids = rec.class_ids(bp.VEHICLES)
    _, centroids = rec.points(bp.CENTROID)
    for frame, p, i, c in zip(frames, positions, ids, centroids, strict=True):
        np.testing.assert_allclose(p, frame.positions, atol=1e-3)
        np.testing.assert_array_equal(i, frame.ids)
        np.testing.assert_allclose(c[0], frame.centroid, atol=1e-3)


def test_map_is_logged_north_up(recording):
    """Rerun's 2D y axis points down, so North (+y ENU) must be logged as -y."""
    path, frames = recording
    rec = RrdRecording(path)
    _, raw = rec.component(bp.VEHICLES, "Points2D:positions")
    np.testing.assert_allclose(raw[0][:, 1], -frames[0].positions[:, 1], atol=1e-3)
    np.testing.assert_allclose(rec.static(bp.SOURCE, "Points2D:positions")[0], [80.0, -60.0])


def test_heatmap_rows_run_from_north_to_south():
    class NorthRamp:
        def value(self, points):
            return points[..., 1]

    image = heatmap(NorthRamp(), (0.0, 100.0, 0.0, 50.0), pixels=100)
    assert image.shape == (50, 100, 3)
    brightness = image.astype(int).sum(axis=-1)
    assert brightness[0].min() > brightness[-1].max()  # top row = northern edge = highest value


def test_vehicles_keep_their_series_slot_when_they_leave_and_join(recording):
    path, frames = recording
    times, ids, delta = RrdRecording(path).vehicle_series(bp.DELTA)
    np.testing.assert_array_equal(ids, [1, 2, 3, 4, 5, 6])
    v3, v6 = delta[:, 2], delta[:, 5]
    assert np.isnan(v3[10:20]).all() and not np.isnan(v3[:10]).any()
    np.testing.assert_allclose(v3[20:30], [f.delta[2] for f in frames[20:30]])
    assert np.isnan(v6[:30]).all()
    np.testing.assert_allclose(v6[30:], [f.delta[5] for f in frames[30:]])


def test_links_and_events_are_recorded(recording):
    path, _ = recording
    rec = RrdRecording(path)
    _, ids, alive = rec.vehicle_series(bp.ALIVE)
    assert alive[1, list(ids).index(3)] == 0.0 and alive[0, list(ids).index(3)] == 1.0
    times, texts, levels = rec.text_log()
    np.testing.assert_allclose(times, [1.0, 3.0])
    assert texts == ["[v3] link lost", "[v6] joined"]
    assert levels == ["WARN", "INFO"]


def test_recorded_and_recomputed_commands_are_separate_series(tmp_path):
    path = tmp_path / "replay.rrd"
    with Recorder(path, recording_name="replay") as rec:
        for k in range(5):
            rec.log_commanded(0.1 * k, np.array([2, 1]), np.array([0.1, -0.1]), "recorded")
            rec.log_commanded(0.1 * k, np.array([1, 2]), np.array([-0.2, 0.2]), "recomputed")
    data = RrdRecording(path)
    _, ids, recorded = data.vehicle_series(f"{bp.COMMANDED}/recorded")
    _, _, recomputed = data.vehicle_series(f"{bp.COMMANDED}/recomputed")
    assert list(ids) == [2, 1]
    np.testing.assert_allclose(recorded, [[0.1, -0.1]] * 5)
    np.testing.assert_allclose(recomputed, [[0.2, -0.2]] * 5)
    assert data.blueprint_count == 2  # the default, then one with the comparison plot


def replay_like_session(path: Path, **options) -> None:
    """What a replay logs: frames of 1-7 vehicles in any order (joins, dropouts), recorded and
    recomputed commands (some for no vehicle), events and link states between the frames,
    several records at one instant, and a link state before the first frame."""
    rng = np.random.default_rng(7)
    with Recorder(path, recording_name="replay", **options) as rec:
        rec.log_links(LinkFrame(t_vehicle=0.0, ids=np.array([4]), alive=np.array([True])))
        for k in range(90):
            ids = rng.permutation(np.arange(1, 8))[: rng.integers(1, 8)] if k % 13 else [4, 2]
            frame = swarm_frame(k, ids=np.asarray(ids, dtype=int))
            rec.log_frame(frame)
            rec.log_commanded(frame.t_vehicle, frame.ids, frame.omega, label="recorded")
            usable = slice(0, k % 3)
            rec.log_commanded(frame.t_vehicle, frame.ids[usable], frame.delta[usable], "recomputed")
            if k % 9 == 0:
                rec.log_event(Event(frame.t_vehicle, EventKind.REJECTED, "error", f"tick {k}"))
                rec.log_event(Event(frame.t_vehicle, EventKind.MODE, "info", "same instant",
                                    vehicle=k % 5 + 1))
            if k % 4 == 0:
                known = np.arange(1, 9)
                rec.log_links(LinkFrame(frame.t_vehicle + 0.05, known, rng.random(8) > 0.3))


def dump(path: Path) -> dict:
    """Everything `fleet.rrd` reads from a recording: per entity, its static components and, on
    both timelines, each temporal component's times and rows."""
    rec = RrdRecording(path)
    out: dict = {"blueprints": rec.blueprint_count, "complete": rec.complete}
    for entity in sorted(rec.entities):
        out[entity, "static"] = {
            name: rec.static(entity, name).tolist() for name in rec.components(entity, static=True)
        }
        for name in sorted(rec.components(entity)):
            for timeline in (bp.VEHICLE_TIME, bp.WALL_TIME):
                times, rows = rec.component(entity, name, timeline)
                out[entity, name, timeline] = (times.tolist(), [r.tolist() for r in rows])
    return out


def assert_same_recording(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        # repr: NaN == NaN, and 0.1 != 0.1000001 (the batched rows must be the same numbers)
        assert repr(a[key]) == repr(b[key]), key


def test_batched_recording_reads_back_the_same_as_the_live_one(tmp_path):
    frames = frames_with_dropout()
    record_session(tmp_path / "live.rrd", frames)
    record_session(tmp_path / "batched.rrd", frames, batch=True, batch_frames=7)
    live, batched = dump(tmp_path / "live.rrd"), dump(tmp_path / "batched.rrd")
    assert len(live[bp.VEHICLES, "Points2D:positions", bp.VEHICLE_TIME][0]) == len(frames)
    assert_same_recording(live, batched)


@pytest.mark.parametrize("batch_frames", [1, 10, 1000])
def test_batched_replay_with_joins_dropouts_and_commands_reads_back_the_same(
    tmp_path, batch_frames
):
    replay_like_session(tmp_path / "live.rrd")
    replay_like_session(tmp_path / "batched.rrd", batch=True, batch_frames=batch_frames)
    live, batched = dump(tmp_path / "live.rrd"), dump(tmp_path / "batched.rrd")
    # Before any frame, a record's wall time is the recorder's own clock: drop that one.
    for data in (live, batched):
        times, rows = data[bp.ALIVE, "Scalars:scalars", bp.WALL_TIME]
        data[bp.ALIVE, "Scalars:scalars", bp.WALL_TIME] = (times[1:], rows)
    assert live[f"{bp.COMMANDED}/recorded", "static"]["SeriesLines:names"][0] == "v4 recorded"
    assert len(live[bp.EVENTS, "TextLog:text", bp.WALL_TIME][0]) == 20
    assert_same_recording(live, batched)


def test_viewer_without_display_still_saves(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    path = tmp_path / "live.rrd"
    with Recorder(path, recording_name="live", viewer=True) as rec:
        rec.log_frame(swarm_frame(0))
        assert "rerun+http://127.0.0.1:" in rec.viewer_note
    assert len(read_points(path)[0]) == 1


KILLED_WRITER = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    sys.path[:0] = [{repo!r}, {tests!r}]
    from test_recording import swarm_frame
    from fleet.record.recorder import Recorder
    rec = Recorder(Path(sys.argv[1]), recording_name="killed", batch=sys.argv[2] == "batch")
    for k in range(100_000):
        rec.log_frame(swarm_frame(k))
        if k == 50:
            rec.flush()
            print("flushed", flush=True)
        time.sleep(0.002)
    """
)


@pytest.mark.parametrize("mode", ["live", "batch"])
def test_frames_flushed_before_a_sigkill_survive(tmp_path, mode):
    path = tmp_path / "killed.rrd"
    script = KILLED_WRITER.format(repo=str(REPO), tests=str(REPO / "tests"))
    child = subprocess.Popen(
        [sys.executable, "-c", script, str(path), mode], stdout=subprocess.PIPE, text=True
    )
    try:
        assert child.stdout.readline().strip() == "flushed"
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.wait()
    killed = RrdRecording(path)
    assert not killed.complete  # no footer: the writer never closed it
    times, positions = killed.points()
    assert len(times) >= 51
    for k in range(51):
        np.testing.assert_allclose(positions[k], swarm_frame(k).positions, atol=1e-3)


UNFLUSHED_BATCH_WRITER = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    sys.path[:0] = [{repo!r}, {tests!r}]
    from test_recording import swarm_frame
    from fleet.record.recorder import FLUSH_INTERVAL, Recorder
    rec = Recorder(Path(sys.argv[1]), recording_name="killed", batch=True, batch_frames=10**9)
    start = time.monotonic()
    for k in range(100_000):
        rec.log_frame(swarm_frame(k))
        if time.monotonic() - start > 1.5 * FLUSH_INTERVAL:
            break
        time.sleep(0.002)
    time.sleep(0.5)  # the writer thread finishes the periodic flush
    print("logged", k + 1, flush=True)
    time.sleep(600)
    """
)


def test_a_batched_recorder_never_flushed_by_hand_keeps_its_first_second_after_a_sigkill(
    tmp_path,
):
    path = tmp_path / "killed.rrd"
    script = UNFLUSHED_BATCH_WRITER.format(repo=str(REPO), tests=str(REPO / "tests"))
    child = subprocess.Popen(
        [sys.executable, "-c", script, str(path)], stdout=subprocess.PIPE, text=True
    )
    try:
        logged = int(child.stdout.readline().split()[1])
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.wait()
    times, positions = RrdRecording(path).points()
    assert 0 < len(times) < logged  # the rows of the last half second were still held
    for k in range(len(times)):
        np.testing.assert_allclose(positions[k], swarm_frame(k).positions, atol=1e-3)


def run_cli(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fleet.cli", *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO), **(env or {})},
        timeout=60,
    )


def test_fleet_view_missing_file_is_a_one_line_error(tmp_path):
    result = run_cli("view", str(tmp_path / "nope.rrd"))
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0
    assert "nope.rrd" in result.stderr and "no such" in result.stderr


def test_fleet_view_rejects_a_file_that_is_not_a_recording(tmp_path):
    bogus = tmp_path / "session.tlog"
    bogus.write_bytes(b"\x00" * 64)
    with pytest.raises(FleetError, match="not a Rerun recording"):
        view.check_recording(bogus)
    with pytest.raises(FleetError, match="session.tlog"):
        RrdRecording(bogus)


def test_fleet_view_without_display_says_how_to_open(recording):
    path, _ = recording
    env = {"DISPLAY": "", "WAYLAND_DISPLAY": ""}
    result = run_cli("view", str(path), env=env)
    assert result.returncode == 0, result.stderr
    assert "no display" in result.stdout and f"rerun {path.name}" in result.stdout
