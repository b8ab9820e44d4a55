"""End to end: the summary counts kinds of events, not their texts or levels."""

from __future__ import annotations

import pytest
from e2e_util import fleet_run, mission_copy
from fakes_util import fakes
from test_run_e2e import MISSIONS

from fleet.record.rrd import RrdRecording

pytestmark = pytest.mark.e2e


def test_vehicle_error_messages_are_not_counted_as_rejected_commands(tmp_path):
    """The aircraft report errors of their own (ArduPilot's "GPS Glitch" is CRITICAL, an EKF
    warning ERROR): the events say so at error level, but no command was refused, so the
    summary's rejected count stays 0."""
    starts = [f"--start={e},{n},100,45" for e, n in ((0, 0), (60, 10), (-30, 50), (20, -60),
                                                     (-50, -20))]
    texts = ("--text", "2:40:CRITICAL:GPS Glitch", "--text", "3:45:ERROR:EKF variance")
    with fakes(*starts, *texts, vehicles=5, speedup=10) as (_, base):
        endpoints = [f"udpout:127.0.0.1:{base + 10 * i}" for i in range(5)]
        mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / "texts.toml",
                               vehicles={"kind": "endpoints", "endpoints": endpoints,
                                         "speedup": 10.0, "wait": 10.0})
        run = fleet_run(mission, tmp_path / "runs")
    assert run.returncode == 0, run.stdout + run.stderr
    assert "error vehicle 2: GPS Glitch" in run.stderr
    assert "error vehicle 3: EKF variance" in run.stderr
    _, lines, levels = RrdRecording(run.folder / "session.rrd").text_log()
    assert ("[v2] vehicle 2: GPS Glitch", "ERROR") in set(zip(lines, levels, strict=True))
    assert run.manifest["summary"]["rejected"] == 0
    assert "rejected commands" not in run.stdout
