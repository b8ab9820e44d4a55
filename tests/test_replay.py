"""`fleet replay` of a real run's tlog: the same ticks, positions and commands as the live
recording; recompute and what-if; damaged files; re-streaming as live MAVLink."""

from __future__ import annotations

import math
import os
import socket
import subprocess
import sys

import numpy as np
import pytest
from e2e_util import ROOT, fleet_run
from fakes_util import free_base_port
from pymavlink import mavutil
from replay_util import replay, ticks

from fleet.mission.check import load_mission
from fleet.playback.reader import TlogReader
from fleet.record import blueprint as bp
from fleet.record.rrd import RrdRecording

MISSION = ROOT / "missions" / "gaussian-5.toml"

# one live flight (the `live` fixture) for the module: under xdist its tests share a worker
pytestmark = [pytest.mark.e2e, pytest.mark.xdist_group("replay-live")]


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """One real `fleet run` of gaussian-5 (fakes at 10x), shared by the tests here."""
    out = tmp_path_factory.mktemp("live") / "runs"
    run = fleet_run(MISSION, out, "--base-port", str(free_base_port(5)))
    assert run.returncode == 0, run.stdout + run.stderr
    return run


@pytest.fixture(scope="module")
def replayed(live, tmp_path_factory):
    """The live run's tlog replayed (mission from its run.json) into a fresh .rrd."""
    out = tmp_path_factory.mktemp("replayed") / "replay.rrd"
    proc = replay(live.folder / "session.tlog", out)
    assert proc.returncode == 0, proc.stderr
    return proc, RrdRecording(out)


def test_replay_matches_the_live_recording_tick_by_tick(live, replayed):
    proc, rec = replayed
    mine, theirs = ticks(rec), ticks(RrdRecording(live.folder / "session.rrd"))
    # Every tick is recorded in the tlog (fleet.link.ticklog), so the k-th is the k-th tick.
    assert len(mine.times) == len(theirs.times) > 0.9 * live.manifest["summary"]["ticks"]
    for a, b, pa, pb in zip(mine.ids, theirs.ids, mine.positions, theirs.positions, strict=True):
        assert np.array_equal(a, b)
        # The same packets through the same StateUpdater, carried forward to the same tick
        # stamp: equal up to the float32 of the .rrd.
        np.testing.assert_allclose(pa, pb, rtol=1e-6, atol=1e-3)
    assert np.array_equal(mine.slots, theirs.slots)
    # The law recomputed on those states gives the turn rates the station's law gave.
    assert np.nanmax(np.abs(mine.omega - theirs.omega)) < 1e-6
    assert np.array_equal(np.isnan(mine.omega), np.isnan(theirs.omega))
    # Times: the station stamps each burst's time_boot_ms with its tick's time and t = 0 is the
    # first tick in both, so they agree to the millisecond resolution of time_boot_ms.
    dt = mine.times - theirs.times
    assert np.abs(dt).max() <= 0.0011
    assert "5 vehicles (v1, v2, v3, v4, v5)" in proc.stdout
    assert "0 bytes skipped" in proc.stdout and proc.stderr == ""


def test_replay_logs_the_link_events_and_states(replayed):
    _, rec = replayed
    _, texts, _ = rec.text_log()
    for sysid in range(1, 6):
        assert any(f"vehicle {sysid} joined" in t for t in texts)
        assert any(f"vehicle {sysid} mode LOITER -> GUIDED" in t for t in texts)
    t_alive, ids, alive = rec.vehicle_series(bp.ALIVE)
    assert sorted(ids) == [1, 2, 3, 4, 5] and len(t_alive) > 10
    # Each vehicle alive from when it joined (NaN before) to the end: no link gaps here.
    assert np.all(alive[np.isfinite(alive)] == 1.0) and np.all(alive[-1] == 1.0)


def test_pymavlink_reads_as_many_packets_as_the_station_logged(live):
    conn = mavutil.mavlink_connection(str(live.folder / "session.tlog"))
    n = 0
    while conn.recv_match() is not None:
        n += 1
    logged = live.manifest["packets"]["tlog"]
    reader = TlogReader(live.folder / "session.tlog")
    assert n == logged == sum(1 for _ in reader) and reader.skipped_bytes == 0


def test_recomputed_commands_equal_the_recorded_ones_with_the_same_mission(replayed):
    proc, rec = replayed
    assert "recomputed with mission gaussian-5" in proc.stdout
    recorded = ticks(rec, f"{bp.COMMANDED}/recorded").omega
    recomputed = ticks(rec, f"{bp.COMMANDED}/recomputed").omega
    assert recorded.shape == recomputed.shape
    np.testing.assert_allclose(recomputed, recorded, atol=1e-6)


def test_a_halved_gain_halves_the_unsaturated_commands(live, replayed, tmp_path):
    proc = replay(live.folder / "session.tlog", tmp_path / "k.rrd", "--k-gamma", "0.25")
    assert proc.returncode == 0, proc.stderr
    # The law's turn rates (before the pacing holds some): the live run's, and the what-if's on
    # the same carried states.
    recorded = ticks(RrdRecording(live.folder / "session.rrd")).omega
    what_if = ticks(RrdRecording(tmp_path / "k.rrd")).omega
    assert recorded.shape == what_if.shape
    mission = load_mission(MISSION)
    limit = 9.80665 * math.tan(math.radians(mission.vehicles.roll_limit_deg)) / 15.0
    free = np.isfinite(recorded) & (np.abs(recorded) < limit - 1e-5)
    assert free.sum() > 100 and (~free & np.isfinite(recorded)).sum() > 10
    # Same telemetry, same heading errors: omega = -k delta scales with k where unsaturated.
    np.testing.assert_allclose(what_if[free], 0.5 * recorded[free], atol=1e-6)
    # Saturated ones had |k delta| >= the limit: at half the gain, at least half the limit,
    # the same way round, and never beyond the limit.
    sat = np.isfinite(recorded) & ~free
    assert np.all(np.sign(what_if[sat]) == np.sign(recorded[sat]))
    assert np.all((np.abs(what_if[sat]) >= 0.5 * limit - 1e-6)
                  & (np.abs(what_if[sat]) <= limit + 1e-6))


def record_start_after(data: bytes, at: int) -> int:
    """The offset of the first tlog record (8-byte timestamp, then a MAVLink 1 or 2 packet)
    starting at or after `at`, walking the framing from the file's start."""
    pos = 0
    while pos < at:
        if data[pos + 8] == 0xFD:  # MAVLink 2: 10-byte header, payload, CRC, maybe a signature
            pos += 8 + 12 + data[pos + 9] + (13 if data[pos + 10] & 1 else 0)
        else:  # 0xFE, MAVLink 1: 6-byte header, payload, CRC
            pos += 8 + 8 + data[pos + 9]
    return pos


def test_a_truncated_tlog_replays_what_is_there_and_warns(live, tmp_path):
    data = (live.folder / "session.tlog").read_bytes()
    cut = tmp_path / "cut.tlog"
    # 5 bytes into the first record past half the file: mid-record. (Half the file plus 5 was
    # mid-record only mostly: once in a while it fell exactly on a record's end.)
    cut.write_bytes(data[: record_start_after(data, len(data) // 2) + 5])
    proc = replay(cut, tmp_path / "cut.rrd")
    assert proc.returncode == 0, proc.stderr
    assert "warning: skipped" in proc.stderr and "truncated record at the end" in proc.stderr
    reader = TlogReader(cut)
    n = sum(1 for _ in reader)
    assert 0 < reader.skipped_bytes < 300 and n > 0.45 * live.manifest["packets"]["tlog"]
    assert f"{n} packets" in proc.stdout


def test_corrupted_bytes_in_the_middle_are_skipped_and_reported(live, tmp_path):
    data = bytearray((live.folder / "session.tlog").read_bytes())
    at = len(data) // 3
    data[at : at + 400] = bytes(range(200)) * 2
    bad = tmp_path / "bad.tlog"
    bad.write_bytes(data)
    proc = replay(bad, tmp_path / "bad.rrd")
    assert proc.returncode == 0, proc.stderr
    line = proc.stderr.strip()
    assert len(line.splitlines()) == 1 and "warning: skipped" in line
    reader = TlogReader(bad)
    n = sum(1 for _ in reader)
    gap = reader.gaps[0]
    assert at - 300 < gap.offset <= at and at + 400 <= gap.offset + gap.length < at + 700
    assert f"at offset {gap.offset}" in line
    # Only the packets the junk overwrote are lost (about 50 bytes each).
    assert live.manifest["packets"]["tlog"] - 20 < n < live.manifest["packets"]["tlog"]
    # ... and the ticks they held: the rest of the flight replays.
    ticks = live.manifest["summary"]["ticks"]
    assert RrdRecording(tmp_path / "bad.rrd").points()[0].size > 0.9 * ticks


@pytest.mark.parametrize("kind", ["text", "png"])
def test_a_file_that_is_not_a_tlog_is_one_line_and_exit_2(tmp_path, kind):
    path = tmp_path / "not.tlog"
    if kind == "text":
        path.write_text("timestamp,lat,lon\n" + "1,2,3\n" * 2000)
    else:
        path.write_bytes((ROOT / "docs" / "recording-example.png").read_bytes())
    proc = replay(path, tmp_path / "x.rrd")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "not a telemetry log" in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "x.rrd").exists()


def test_to_udp_streams_the_vehicles_packets_as_live_mavlink(live, tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    listener = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
    listener.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    tlog = live.folder / "session.tlog"
    proc = subprocess.Popen(
        [sys.executable, "-m", "fleet.cli", "replay", str(tlog), "--to",
         f"udp:127.0.0.1:{port}", "--speed", "4", "--out", str(tmp_path / "s.rrd")],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    heartbeats: set[int] = set()
    positions: dict[int, list] = {}
    sources: set[int] = set()
    try:
        while True:
            msg = listener.recv_match(blocking=True, timeout=1.0)
            if msg is None:
                if proc.poll() is not None:
                    break
                continue
            sources.add(msg.get_srcSystem())
            if msg.get_type() == "HEARTBEAT":
                heartbeats.add(msg.get_srcSystem())
            elif msg.get_type() == "GLOBAL_POSITION_INT":
                positions.setdefault(msg.get_srcSystem(), []).append((msg.time_boot_ms, msg.lat,
                                                                      msg.lon))
    finally:
        listener.close()
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert heartbeats == {1, 2, 3, 4, 5} == set(positions) == sources  # never the station's 255
    recorded: dict[int, set] = {}
    for _, m in TlogReader(tlog):
        if m.get_type() == "GLOBAL_POSITION_INT":
            recorded.setdefault(m.get_srcSystem(), set()).add((m.time_boot_ms, m.lat, m.lon))
    for sysid, got in positions.items():
        assert set(got) <= recorded[sysid] and len(got) > 0.5 * len(recorded[sysid])
        assert [t for t, _, _ in got] == sorted(t for t, _, _ in got)  # in the recorded order
    assert "streamed to udp:127.0.0.1" in out


def test_replay_without_a_mission_still_finds_the_vehicles(live, tmp_path):
    lonely = tmp_path / "session.tlog"  # no run.json beside it
    lonely.write_bytes((live.folder / "session.tlog").read_bytes())
    proc = replay(lonely, tmp_path / "plain.rrd")
    assert proc.returncode == 0, proc.stderr
    assert "5 vehicles" in proc.stdout and "recomputed" not in proc.stdout
    rec = RrdRecording(tmp_path / "plain.rrd")
    assert f"{bp.COMMANDED}/recomputed" not in rec.entities
    assert len(ticks(rec, f"{bp.COMMANDED}/recorded").times) > 0.9 * live.manifest["summary"][
        "ticks"]
    wrong = replay(lonely, tmp_path / "k.rrd", "--k-gamma", "2")
    assert wrong.returncode == 2 and "--mission" in wrong.stderr

