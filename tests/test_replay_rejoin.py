"""`fleet replay` of a flight with a drop-out: the vehicle flying back into the formation is
kept out of the replayed sums as it was out of the live ones (its commands carry the station's
marker), and the recomputed commands equal the recorded ones."""

from __future__ import annotations

import numpy as np
import pytest
from e2e_util import MISSIONS, fleet_run
from fakes_util import free_base_port
from replay_util import replay

from fleet.record import blueprint as bp
from fleet.record.rrd import RrdRecording

pytestmark = pytest.mark.e2e


@pytest.mark.slow
def test_a_replayed_drop_out_keeps_the_rejoining_vehicle_out_of_the_sums(tmp_path):
    run = fleet_run(MISSIONS / "dropout.toml", tmp_path / "runs",
                    "--base-port", str(free_base_port(5)))
    assert run.returncode == 0, run.stdout + run.stderr
    proc = replay(run.folder / "session.tlog", tmp_path / "replay.rrd")
    assert proc.returncode == 0, proc.stderr
    live, replayed = RrdRecording(run.folder / "session.rrd"), RrdRecording(tmp_path / "replay.rrd")
    _, live_ids = live.class_ids(bp.VEHICLES)
    _, replay_ids = replayed.class_ids(bp.VEHICLES)
    assert len(live_ids) == len(replay_ids)
    assert all(set(a.tolist()) == set(b.tolist())
               for a, b in zip(live_ids, replay_ids, strict=True))
    assert any(2 not in ids for ids in live_ids[len(live_ids) // 3:])  # it was out a while
    _, _, recorded = replayed.vehicle_series(f"{bp.COMMANDED}/recorded")
    _, _, recomputed = replayed.vehicle_series(f"{bp.COMMANDED}/recomputed")
    np.testing.assert_allclose(recomputed, recorded, atol=1e-6)
