"""End to end: the summary counts kinds of events, not their texts or levels."""

from __future__ import annotations

import pytest
from e2e_util import fly_against_fakes

from fleet.record.rrd import RrdRecording

pytestmark = pytest.mark.e2e


@pytest.mark.slow
def test_vehicle_error_messages_are_not_counted_as_rejected_commands(tmp_path):
    """The aircraft report errors of their own (ArduPilot's "GPS Glitch" is CRITICAL, an EKF
    warning ERROR): the events say so at error level, but no command was refused, so the
    summary's rejected count stays 0."""
    run, _ = fly_against_fakes(tmp_path, "texts", "--text", "2:+30:CRITICAL:GPS Glitch",
                               "--text", "3:+35:ERROR:EKF variance")
    assert run.returncode == 0, run.stdout + run.stderr
    assert "error vehicle 2: GPS Glitch" in run.stderr
    assert "error vehicle 3: EKF variance" in run.stderr
    _, lines, levels = RrdRecording(run.folder / "session.rrd").text_log()
    assert ("[v2] vehicle 2: GPS Glitch", "ERROR") in set(zip(lines, levels, strict=True))
    assert run.manifest["summary"]["rejected"] == 0
    assert "rejected commands" not in run.stdout
