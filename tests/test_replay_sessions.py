"""Replaying sessions that did not end well, and tlogs written by another program."""

from __future__ import annotations

import json
import math
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from e2e_util import ROOT, mission_copy, tlog_tracks
from fakes_util import fakes, free_base_port
from replay_util import (
    children,
    popen_run,
    record_with_pymavlink,
    replay,
    stop_orphans,
    wait_for_commands,
)

from fleet.mission.check import load_mission
from fleet.playback.reader import TlogReader
from fleet.record import blueprint as bp
from fleet.record.rrd import RrdRecording

MISSION = ROOT / "missions" / "gaussian-5.toml"

pytestmark = pytest.mark.e2e


def endless(tmp_path) -> Path:
    """The default mission with a hold and a duration it cannot reach (a million seconds of
    vehicle time): it ends only by the signal a test sends, however slow or busy the machine."""
    return mission_copy(MISSION, tmp_path / "endless.toml", run={"duration": 1e6, "hold": 1e6})


@pytest.mark.slow
def test_sigkill_mid_flight_leaves_a_tlog_that_replays_to_within_a_second(tmp_path):
    out = tmp_path / "runs"
    proc = popen_run(endless(tmp_path), out, free_base_port(5))
    orphans: list[int] = []
    try:
        folder = wait_for_commands(out, 5 * 200, proc)  # 200 ticks of 5 vehicles
        orphans = children(proc.pid)  # the fakes, which a SIGKILLed station cannot stop
        killed_at = time.time()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        stop_orphans(orphans)
    assert json.loads((folder / "run.json").read_text())["status"] == "running"
    reader = TlogReader(folder / "session.tlog")
    last = max(ts for ts, _ in reader)
    # Flushed every 0.5 s of wall time: at most that much (plus a partial write) is lost.
    assert 0.0 <= killed_at - last < 1.0
    result = replay(folder / "session.tlog", tmp_path / "killed.rrd")
    assert result.returncode == 0, result.stderr
    times, _ = RrdRecording(tmp_path / "killed.rrd").points()
    assert len(times) >= 100 and "5 vehicles" in result.stdout


def test_ctrl_c_leaves_complete_files(tmp_path):
    out = tmp_path / "runs"
    proc = popen_run(endless(tmp_path), out, free_base_port(5))
    try:
        folder = wait_for_commands(out, 5 * 50, proc)  # mid-flight: seeking, 50 ticks in
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert code == 130
    manifest = json.loads((folder / "run.json").read_text())
    assert manifest["status"] == "interrupted" and manifest["ended"] is not None
    live = RrdRecording(folder / "session.rrd")
    assert live.complete
    reader = TlogReader(folder / "session.tlog")
    packets = sum(1 for _ in reader)
    assert packets > 1000 and reader.skipped_bytes == 0 and reader.bad_packets == 0
    result = replay(folder / "session.tlog", tmp_path / "interrupted.rrd")
    assert result.returncode == 0 and result.stderr == ""
    # Every tick the live recording holds is in the replay (the replay may hold one more: a
    # burst sent as the interrupt arrived, before its frame was logged).
    live_t, _ = live.points()
    replay_t, _ = RrdRecording(tmp_path / "interrupted.rrd").points()
    assert len(live_t) - 1 <= len(replay_t) <= len(live_t) + 1


def test_a_tlog_written_by_pymavlink_replays(tmp_path):
    tlog = tmp_path / "pymavlink.tlog"
    with fakes(vehicles=3, speedup=5.0) as (_, base):
        record_with_pymavlink(tlog, base, vehicles=3, sim_seconds=10.0)
    result = replay(tlog, tmp_path / "foreign.rrd")
    assert result.returncode == 0, result.stderr
    assert "3 vehicles (v1, v2, v3)" in result.stdout and "0 bytes skipped" in result.stdout
    rec = RrdRecording(tmp_path / "foreign.rrd")
    times, positions = rec.points(bp.VEHICLES)
    _, ids = rec.class_ids(bp.VEHICLES)
    # No station commands in this log: frames are sampled at 10 Hz of vehicle time.
    assert len(times) > 50 and np.all(np.diff(times) > 0)
    assert all(sorted(i) == [1, 2, 3] for i in ids[5:])
    # Plausible: the fakes' own tracks (independent of the replay's origin) through pymavlink.
    tracks = tlog_tracks(tlog, load_mission(MISSION).vehicles.home[:2])
    for k in (1, 2, 3):
        t = np.array([tt for tt, i in zip(times, ids, strict=True) if k in i])
        mine = np.array([p[list(i).index(k)] for p, i in zip(positions, ids, strict=True)
                         if k in i])
        speed = np.linalg.norm(np.diff(mine, axis=0), axis=1) / np.diff(t)
        assert 10.0 < np.median(speed) < 30.0  # m/s: flying at cruise airspeed
        # Every replayed position lies on the track pymavlink's own reader gives (the origins
        # differ, so compare displacements from the first position).
        track = tracks[k] - tracks[k][0]
        offset = mine - mine[0]
        gap = np.min(np.linalg.norm(offset[:, None, :] - track[None, :, :], axis=2), axis=1)
        assert gap.max() < 20.0  # metres: the first sample may be a few packets in
    first = np.array([positions[5][list(ids[5]).index(k)] for k in (1, 2, 3)])
    spacing = [np.linalg.norm(first[a] - first[b]) for a, b in ((0, 1), (1, 2), (0, 2))]
    assert all(math.isfinite(d) and 10.0 < d < 2000.0 for d in spacing)
    assert os.path.getsize(tmp_path / "foreign.rrd") > 0
