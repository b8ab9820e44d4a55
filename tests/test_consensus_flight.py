"""Consensus flown live: the station holds each aircraft's onboard estimates, fed only by those
its comms graph lets it hear, and sends each its own turn, against the fakes over real UDP;
replay's recompute gives the recorded commands, lost messages and all."""

from __future__ import annotations

import numpy as np
import pytest
from e2e_util import MISSIONS, fleet_run, mission_copy
from fakes_util import free_base_port
from replay_util import replay, ticks

from fleet.record import blueprint as bp
from fleet.record.rrd import RrdRecording


@pytest.mark.e2e
@pytest.mark.slow
def test_the_station_flies_consensus_and_replay_recomputes_its_turns(tmp_path):
    mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / "consensus.toml",
                           control={"estimation": "consensus"},
                           comms={"model": "range", "range": 300.0, "rounds": 20, "loss": 0.2})
    run = fleet_run(mission, tmp_path / "runs", "--base-port", str(free_base_port(5)))
    assert run.returncode == 0, run.stdout + run.stderr
    summary = run.manifest["summary"]
    assert summary["converged"]
    consensus = summary["consensus"]
    assert consensus["ticks"] > 100
    # 20 rounds a tick keep every aircraft's own m_d near the central one most of the time
    assert consensus["worst_angle_deg"]["median"] < 10.0
    assert "consensus: each vehicle its own m_d" in run.stdout, run.stdout
    rec = RrdRecording(run.folder / "session.rrd")
    assert {bp.OWN_M_D, bp.WORST_ANGLE, bp.COMMS_GRAPH, bp.COMMS_PARTS} <= rec.entities
    same = replay(run.folder / "session.tlog", tmp_path / "same.rrd")
    assert same.returncode == 0, same.stderr
    rec = RrdRecording(tmp_path / "same.rrd")
    recorded = ticks(rec, f"{bp.COMMANDED}/recorded").omega
    recomputed = ticks(rec, f"{bp.COMMANDED}/recomputed").omega
    assert np.isfinite(recorded).sum() > 500
    np.testing.assert_allclose(recomputed, recorded, atol=1e-6)
    # the same telemetry with one round a tick, each aircraft hearing only its nearest,
    # commands other turns: the recompute runs the mission's comms, not a central law
    sparse = mission_copy(mission, tmp_path / "sparse.toml",
                          comms={"model": "knn", "k": 1, "rounds": 1, "loss": 0.0})
    other = replay(run.folder / "session.tlog", tmp_path / "sparse.rrd", "--mission",
                   str(sparse))
    assert other.returncode == 0, other.stderr
    what_if = ticks(RrdRecording(tmp_path / "sparse.rrd"), f"{bp.COMMANDED}/recomputed").omega
    both = np.isfinite(what_if) & np.isfinite(recorded)
    assert np.mean(np.abs(what_if[both] - recorded[both]) > 1e-4) > 0.2
