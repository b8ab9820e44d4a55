"""End to end: `fleet run` in a subprocess flies fake aircraft (another process) over UDP."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from e2e_util import (
    MISSIONS,
    fleet,
    fleet_run,
    fly_against_fakes,
    mission_copy,
    tlog_tracks,
)
from fakes_util import free_base_port
from pymavlink import mavutil

from fleet.mission.check import load_mission
from fleet.record import blueprint as bp
from fleet.record.rrd import RrdRecording

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.e2e
# the tests of default_run, one flight, on one xdist worker (which flies it once)
ONE_FLIGHT = pytest.mark.xdist_group("default-run")


@ONE_FLIGHT
def test_default_mission_reaches_the_source(default_run):
    mission = load_mission(MISSIONS / "gaussian-5.toml")
    assert "gaussian-5: converged" in default_run.stdout
    final = float(re.search(r"final distance of the centroid to the source: ([\d.]+) m",
                            default_run.stdout).group(1))
    assert final < mission.run.epsilon
    summary = default_run.manifest["summary"]
    assert summary["converged"] and summary["final_distance"] < mission.run.epsilon
    # Flying 1 km at 15 m/s takes about 62 s; the swarm should not need much more.
    assert summary["time_to_source"] < 2.0 * summary["straight_line_bound"]
    assert str(default_run.folder / "session.rrd") in default_run.stdout


@ONE_FLIGHT
def test_recording_shows_the_same_convergence(default_run):
    rec = RrdRecording(default_run.folder / "session.rrd")
    expected = {bp.FIELD, bp.SOURCE, bp.VEHICLES, bp.HEADINGS, bp.CENTROID, bp.M_D,
                bp.DISTANCE, bp.SIGMA_CENTROID, bp.L_HAT_NORM, bp.DELTA, bp.OMEGA, bp.ALIVE,
                bp.EVENTS}
    assert expected <= rec.entities
    times, distance = rec.scalars(bp.DISTANCE)
    ticks = default_run.manifest["summary"]["ticks"]
    assert len(times) == ticks
    rate = default_run.manifest["summary"]["link"]["tick_hz"]
    assert rate <= load_mission(MISSIONS / "gaussian-5.toml").control.rate_hz
    # One frame per control tick at the rate the link budget carries, in vehicle time.
    assert abs(ticks / times[-1] - rate) < 0.15 * rate
    assert distance[0, 0] > 900 and distance[-1, 0] < 100
    t_pos, positions = rec.points(bp.VEHICLES)
    assert len(t_pos) == ticks and all(p.shape == (5, 2) for p in positions)
    centroids = np.array([p.mean(axis=0) for p in positions])
    np.testing.assert_allclose(np.linalg.norm(centroids - [800, 600], axis=1), distance[:, 0],
                               atol=0.5)


@ONE_FLIGHT
def test_logged_positions_are_the_fakes_trajectories(default_run):
    """Every position in the recording lies on the track that vehicle sent in its telemetry."""
    mission = load_mission(MISSIONS / "gaussian-5.toml")
    tracks = tlog_tracks(default_run.folder / "session.tlog", mission.vehicles.home[:2])
    assert sorted(tracks) == [1, 2, 3, 4, 5]
    rec = RrdRecording(default_run.folder / "session.rrd")
    _, positions = rec.points(bp.VEHICLES)
    _, ids = rec.class_ids(bp.VEHICLES)
    # The recording holds where the law saw each vehicle: its last report carried forward to
    # the tick (fleet.core.predict), within the prediction's own error of the reported track.
    p95 = default_run.manifest["summary"]["link"]["prediction"]["p95_m"]
    for k in (1, 3, 5):
        logged = np.array([p[list(i).index(k)] for p, i in zip(positions, ids, strict=True)])
        track = tracks[k]
        gap = np.min(np.linalg.norm(logged[::25, None, :] - track[None, :, :], axis=2), axis=1)
        assert np.median(gap) < 0.5 and gap.max() < 2.0 + 2.0 * p95, (np.median(gap), gap.max())
    # And the fakes flew the swarm far from where they started.
    start = np.array([t[0] for t in tracks.values()])
    end = np.array([t[-1] for t in tracks.values()])
    assert np.linalg.norm(end.mean(0) - start.mean(0)) > 800


@pytest.mark.slow
def test_dropout_loses_two_keeps_seeking_and_takes_one_back(tmp_path):
    out = tmp_path / "runs"
    run = fleet_run(MISSIONS / "dropout.toml", out, "--base-port", str(free_base_port(5)))
    assert run.returncode == 0, run.stdout + run.stderr
    rec = RrdRecording(run.folder / "session.rrd")
    t_ev, texts, _ = rec.text_log()
    lost = {int(m.group(1)): t for t, x in zip(t_ev, texts, strict=True)
            if (m := re.search(r"vehicle (\d+) lost", x))}
    back = {int(m.group(1)): t for t, x in zip(t_ev, texts, strict=True)
            if (m := re.search(r"vehicle (\d+) back", x))}
    assert set(lost) == {2, 4} and set(back) == {2}
    t_pos, ids = rec.class_ids(bp.VEHICLES)
    silence = {int(m.group(1)): float(m.group(2)) for x in texts
               if (m := re.search(r"vehicle (\d+) lost: nothing heard for ([\d.]+) s", x))}
    for sysid, t_lost in lost.items():
        # Declared as soon as 3 s of vehicle time pass without any packet (checked at the
        # link's housekeeping period), not later.
        assert 3.0 <= silence[sysid] < 3.5
        last_seen = max(t for t, i in zip(t_pos, ids, strict=True) if sysid in i and t < t_lost)
        # It left the sums when its position went stale (1 s), before it was declared lost.
        assert 0.0 < t_lost - last_seen <= 3.0
        # While lost, the vehicle is out of the sums (not in the frames).
        assert all(sysid not in i for t, i in zip(t_pos, ids, strict=True)
                   if t_lost < t < back.get(sysid, np.inf))
    assert any(2 in i for t, i in zip(t_pos, ids, strict=True) if t > back[2])
    assert all(4 not in i for t, i in zip(t_pos, ids, strict=True) if t > lost[4])
    summary = run.manifest["summary"]
    assert summary["converged"] and summary["lost"] == {"2": 1, "4": 1}


def test_endpoints_that_never_answer_end_with_one_line(tmp_path):
    port = free_base_port(3)
    mission = mission_copy(MISSIONS / "sitl-example.toml", tmp_path / "silent.toml",
                           vehicles={"endpoints": [f"udpout:127.0.0.1:{port + 10 * i}"
                                                   for i in range(3)], "wait": 1.0})
    run = fleet_run(mission, tmp_path / "runs")
    assert run.returncode == 3
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "only 0 of 3 vehicles answered" in lines[0]
    assert "Traceback" not in run.stderr
    assert run.manifest["status"] == "failed"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "missions/absent.toml"], "no such mission file"),
        (["run", "missions/gaussian-5.toml", "--base-port", "80"], "--base-port: expected"),
        (["run"], "the following arguments are required"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, message):
    proc = fleet(*args, cwd=ROOT)
    assert proc.returncode == 2
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_a_rejected_mode_change_is_named_and_retried(tmp_path):
    """Vehicle 3 refuses GUIDED twice: the station names the error, retries, and flies it; the
    start waits for it (two retry waits, well inside SETTLE_GRACE), so it seeks from the first
    tick with the others."""
    mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / "reject.toml",
                           vehicles={"rejects": [{"vehicle": 3, "command": "DO_SET_MODE",
                                                  "count": 2}]})
    run = fleet_run(mission, tmp_path / "runs", "--base-port", str(free_base_port(5)))
    assert run.returncode == 0, run.stdout + run.stderr
    assert "vehicle 3: DO_SET_MODE rejected with FAILED" in run.stderr
    assert run.stderr.count("vehicle 3: will retry DO_SET_MODE") == 2
    rec = RrdRecording(run.folder / "session.rrd")
    _, texts, levels = rec.text_log()
    assert sum("DO_SET_MODE rejected with FAILED" in x for x in texts) == 2
    assert "ERROR" in levels
    t_pos, ids = rec.class_ids(bp.VEHICLES)
    assert 3 in ids[0] and len(ids[0]) == 5
    assert run.manifest["summary"]["rejected"] == 2


@pytest.mark.slow
def test_vehicles_on_the_ground_take_off_then_seek_with_their_own_sensors(tmp_path):
    """On the ground, disarmed in MANUAL (as SITL starts): TAKEOFF, arm, climb, GUIDED, seek —
    here with the aircraft's own NAMED_VALUE_FLOAT "FIELD" readings instead of the model."""
    mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / "ground.toml",
                           vehicles={"on_ground": True}, sensor={"source": "vehicle"})
    run = fleet_run(mission, tmp_path / "runs", "--base-port", str(free_base_port(5)))
    assert run.returncode == 0, run.stdout + run.stderr
    assert all(f"vehicle {i} is on the ground: taking off" in run.stderr for i in range(1, 6))
    rec = RrdRecording(run.folder / "session.rrd")
    _, texts, _ = rec.text_log()
    assert sum("mode MANUAL -> TAKEOFF" in x for x in texts) == 5
    assert sum("mode TAKEOFF -> GUIDED" in x for x in texts) == 5
    assert run.manifest["summary"]["converged"]
    # The station asked for the aircraft's readings and got them from every vehicle; the
    # controller drops vehicles without one, so converging with all five means it used them.
    conn = mavutil.mavlink_connection(str(run.folder / "session.tlog"))
    senders = set()
    while (msg := conn.recv_match(type="NAMED_VALUE_FLOAT")) is not None:
        if msg.name == "FIELD":
            senders.add(msg.get_srcSystem())
    assert senders == {1, 2, 3, 4, 5}
    _, ids = rec.class_ids(bp.VEHICLES)
    assert sum(len(i) == 5 for i in ids) > 0.95 * len(ids)


@pytest.mark.slow
def test_endpoints_mission_flies_separately_started_aircraft_without_guided_slew(tmp_path):
    """The SITL path: the mission names endpoints of aircraft started elsewhere. These answer
    UNSUPPORTED to MAV_CMD_GUIDED_CHANGE_ALTITUDE (ArduPlane built without guided slew), so the
    station gives the altitude layers with MAV_CMD_DO_CHANGE_ALTITUDE instead."""
    run, mission = fly_against_fakes(tmp_path, "sitl", "--no-guided-slew", aircraft=4)
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stderr.count("GUIDED_CHANGE_ALTITUDE rejected with UNSUPPORTED; sending "
                            "DO_CHANGE_ALTITUDE instead") == 4
    assert run.manifest["summary"]["rejected"] == 0  # each layer was given: nothing refused
    _, texts, _ = RrdRecording(run.folder / "session.rrd").text_log()
    assert sum(x.endswith(": DO_CHANGE_ALTITUDE accepted") for x in texts) == 4
    tracks = {}
    conn = mavutil.mavlink_connection(str(run.folder / "session.tlog"))
    while (msg := conn.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        tracks.setdefault(msg.get_srcSystem(), []).append(msg.relative_alt / 1000)
    layers = load_mission(mission).vehicles
    for sysid, alts in tracks.items():
        assert abs(alts[-1] - (layers.altitude + (sysid - 1) * layers.altitude_step)) < 1.0
    assert run.manifest["summary"]["converged"]


@pytest.mark.slow
def test_a_pilot_taking_a_vehicle_out_of_guided_is_respected(tmp_path):
    """Vehicle 2 switches itself to RTL 25 s into its guided flight (a pilot's switch, or a
    failsafe; counted from its GUIDED so a slow start cannot make it precede the station's
    GUIDED): the station names it, takes it out of the swarm and never switches it back."""
    run, _ = fly_against_fakes(tmp_path, "pilot", "--mode-at", "2:+25:RTL")
    assert run.returncode == 0, run.stdout + run.stderr
    assert "vehicle 2 left GUIDED (now RTL): out of the swarm" in run.stderr
    conn = mavutil.mavlink_connection(str(run.folder / "session.tlog"))
    guided_requests = 0
    while (msg := conn.recv_match(type="COMMAND_LONG")) is not None:
        if msg.get_srcSystem() == 255 and msg.target_system == 2 and msg.command == 176:
            guided_requests += msg.param2 == 15
    assert guided_requests == 1  # the first GUIDED only: no fight with the pilot
    rec = RrdRecording(run.folder / "session.rrd")
    t_ev, texts, _ = rec.text_log()
    t_left = next(t for t, x in zip(t_ev, texts, strict=True) if "vehicle 2 left GUIDED" in x)
    t_pos, ids = rec.class_ids(bp.VEHICLES)
    assert all(2 not in i for t, i in zip(t_pos, ids, strict=True) if t > t_left)
    assert any(2 in i for t, i in zip(t_pos, ids, strict=True) if t < t_left)


def test_fakes_dying_mid_flight_end_the_run_with_one_line(tmp_path):
    from replay_util import wait_for_commands

    port = free_base_port(5)
    out = tmp_path / "runs"
    out.mkdir()
    # a hold and a duration it cannot reach: the flight is still on when the fakes die
    mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / "endless.toml",
                           run={"duration": 1e6, "hold": 1e6})
    proc = subprocess.Popen(
        [sys.executable, "-m", "fleet.cli", "run", str(mission), "--out",
         str(out), "--base-port", str(port)], cwd=tmp_path, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    deadline = time.monotonic() + 30
    pid = None
    while pid is None and time.monotonic() < deadline:
        pid = _process_with_args("fakes", "--base-port", str(port))
        time.sleep(0.2)
    assert pid is not None
    wait_for_commands(out, 5 * 20, proc)  # well into the flight: 20 ticks of turn commands
    os.kill(pid, signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 3, stdout + stderr
    last = stderr.strip().splitlines()[-1]
    assert last.startswith("fleet run: error: the fake autopilots stopped (exit -9)")
    assert "Traceback" not in stderr


@pytest.mark.slow
def test_a_grid_field_whose_edge_the_swarm_crosses(tmp_path):
    """Vehicles outside a gridded field's extent (no fill value) leave the sums with a warning
    instead of ending the run; the swarm still finds the grid's peak."""
    from fleet.core.fields import GaussianField

    extent = (-40.0, 1300.0, -60.0, 1100.0)
    xs, ys = np.linspace(extent[0], extent[1], 135), np.linspace(extent[2], extent[3], 117)
    grid = GaussianField.isotropic(1.0, (800.0, 600.0), 400.0).value(
        np.stack(np.meshgrid(xs, ys), axis=-1))
    np.save(tmp_path / "plume.npy", grid)
    text = (MISSIONS / "gaussian-5.toml").read_text()
    field = text[text.index("[field]"):text.index("[swarm]")]
    mission = tmp_path / "grid.toml"
    mission.write_text(text.replace(field, '[field]\nkind = "grid"\npath = "plume.npy"\n'
                                           f"extent = {list(extent)}\n\n"))
    run = fleet_run(mission, tmp_path / "runs", "--base-port", str(free_base_port(5)))
    assert run.returncode == 0, run.stdout + run.stderr
    assert "is outside the field's extent" in run.stderr
    assert run.manifest["summary"]["converged"]


def _process_with_args(*words: str) -> int | None:
    """The pid of a process whose command line holds `words` in order, read from /proc."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            args = (entry / "cmdline").read_bytes().decode(errors="replace").split("\0")
        except OSError:
            continue
        joined = " ".join(args)
        if " ".join(words[1:]) in joined and words[0] in args:
            return int(entry.name)
    return None
