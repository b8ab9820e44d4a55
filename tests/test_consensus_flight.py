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


@pytest.mark.e2e
@pytest.mark.slow
def test_a_swarm_whose_comms_graph_splits_seeks_in_parts_until_they_join_and_loses_no_direction(
        tmp_path):
    # gaussian-5 sets off with its five aircraft up to 160 m apart: within 100 m they are two
    # parts within a second, each seeks the source on its own, and near it they hear each
    # other again. Meanwhile vehicle 2 goes silent for 4 s (from about 5 s into the mission):
    # who flies changes, the estimates begin afresh, and an aircraft cut off from the others
    # has none of its own. It once lost the direction it held, and flew straight on, off the
    # map: each keeps it.
    mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / "split.toml",
                           control={"estimation": "consensus"},
                           comms={"model": "range", "range": 100.0, "rounds": 20},
                           vehicles={"faults": [{"vehicle": 2, "silent_at": 10.0,
                                                 "back_at": 14.0}]})
    run = fleet_run(mission, tmp_path / "runs", "--base-port", str(free_base_port(5)))
    assert run.returncode == 0, run.stdout + run.stderr
    lines = run.stderr.splitlines()  # the events
    split = next(i for i, line in enumerate(lines) if "comms graph in 2 parts" in line)
    assert "warn" in lines[split] and "each part seeks on its own" in lines[split]
    assert any("comms graph connected again" in line for line in lines[split:])
    assert any("vehicle 2 lost" in line for line in lines)
    summary = run.manifest["summary"]
    assert summary["converged"]
    assert 0.0 < summary["consensus"]["split_fraction"] < 0.5
    # every aircraft in the sums has a direction, from the first seconds until vehicle 2 is
    # let back into them (it comes back from afar, with none of its own yet; events are
    # printed to 0.1 s)
    back = next((event_time(line) for line in lines if "vehicle 2 is inside" in line), 1e9)
    t, arrows = RrdRecording(run.folder / "session.rrd").component(bp.OWN_M_D,
                                                                   "Arrows2D:vectors")
    without = [ti for ti, a in zip(t, arrows, strict=True)
               if 2.0 < ti < back - 0.1 and (np.hypot(*a.astype(float).T) < 1e-6).any()]
    assert len(t) > 500 and not without, without[:5]


def event_time(line: str) -> float:
    """The mission time of an event line, "[   12.3 s] info  ..."."""
    return float(line.split("]")[0].strip("[ s"))
