"""End to end: telemetry no aircraft sends is dropped and counted; the mission flies on."""

from __future__ import annotations

import numpy as np
import pytest
from e2e_util import fleet, fly_against_fakes

from fleet.record import blueprint as bp
from fleet.record.rrd import RrdRecording

pytestmark = pytest.mark.e2e

WILD = ("clock", "attitude", "airspeed", "position", "jump")


@pytest.mark.slow
def test_wild_telemetry_is_dropped_counted_and_never_reaches_the_controller(tmp_path):
    """Each vehicle sends one kind of wild value for 20 s mid-mission (from 10 s into its guided
    flight, however long the station took to start), among its good telemetry: a time_boot_ms
    50 days ahead (today's station ended the mission, "all vehicles lost"), a NaN yaw 49 days
    ahead (the vehicle left for good, NaN in the recording), infinite airspeed (45 degree
    banks), lat/lon at the int32 limit (positions of 3e7 m) and a 5 km GPS glitch. Now every
    such reading is dropped and counted per vehicle, the recording holds only sane positions
    and finite turn rates, and the swarm reaches the source. Its replay drops the same
    readings."""
    wild = [f"--wild={i}:+10:+30:{kind}" for i, kind in enumerate(WILD, start=1)]
    run, _ = fly_against_fakes(tmp_path, "wild", *wild)
    assert run.returncode == 0, run.stdout + run.stderr
    summary = run.manifest["summary"]
    assert summary["converged"], run.stdout
    assert summary["lost"] == {}, run.stdout
    bad = {int(k): v for k, v in summary["bad_readings"].items()}
    assert set(bad) == {1, 2, 3, 4, 5} and min(bad.values()) >= 50, bad
    assert "bad readings dropped: v1 x" in run.stdout
    assert "vehicle 4: dropped GLOBAL_POSITION_INT (lat/lon" in run.stderr

    rec = RrdRecording(run.folder / "session.rrd")
    _, positions = rec.points()
    assert max(np.abs(p).max() for p in positions) < 5000.0
    _, ids, omega = rec.vehicle_series(bp.OMEGA)
    assert not np.isinf(omega).any()
    for k, sysid in enumerate(ids):  # every vehicle kept flying in the sums
        assert np.isfinite(omega[:, k]).mean() > 0.8, sysid

    replay = fleet("replay", str(run.folder / "session.tlog"), "--out",
                   str(tmp_path / "replay.rrd"), cwd=tmp_path)
    assert replay.returncode == 0, replay.stderr
    counts = ", ".join(f"v{i} x{n}" for i, n in sorted(bad.items()))
    assert f"bad readings dropped (as the station dropped them): {counts}" in replay.stderr
