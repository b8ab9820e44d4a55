"""The faint plume flown live (missions/faint-plume.toml against the fakes, real UDP): the
station finds no gradient above the sensor noise where the swarm starts, flies the expanding
square of fleet.core.search until one stands out, then seeks and converges."""

from __future__ import annotations

import re

import numpy as np
import pytest
from e2e_util import MISSIONS, fleet_run, mission_copy
from fakes_util import free_base_port

from fleet.record import blueprint as bp
from fleet.record.rrd import RrdRecording

pytestmark = pytest.mark.e2e


@pytest.mark.slow
def test_the_faint_plume_is_searched_then_sought(tmp_path):
    run = fleet_run(MISSIONS / "faint-plume.toml", tmp_path / "runs",
                    "--base-port", str(free_base_port(5)))
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.manifest["summary"]["converged"]
    rec = RrdRecording(run.folder / "session.rrd")
    t_ev, texts, _ = rec.text_log()
    began = [t for t, x in zip(t_ev, texts, strict=True)
             if re.search(r"no gradient above the noise .*: searching, an expanding square of "
                          r"188 m legs", x)]
    found = [t for t, x in zip(t_ev, texts, strict=True) if "gradient found" in x]
    assert began and began[0] < 1.0  # at once: it starts in the faint plume
    assert found and found[0] > began[0]
    t_s, searching = rec.scalars(bp.SEARCHING)
    assert np.all(searching[(t_s > began[0]) & (t_s < found[0]), 0] == 1.0)
    t_c, centroid = rec.points(bp.CENTROID)
    centroid = np.array([c[0] for c in centroid])
    # While searching the centroid flew the square's legs, not a noise direction: it went
    # round the first two corners (188 m out, 188 m to the left: 266 m from the start) before
    # the gradient was found.
    during = centroid[(t_c > began[0]) & (t_c < found[0])]
    assert np.max(np.linalg.norm(during - during[0], axis=1)) > 250.0
    # Once found, it flew to the source: within epsilon at the end.
    t_d, distance = rec.scalars(bp.DISTANCE)
    assert distance[-1, 0] < 100.0 < distance[t_d < found[0], 0].min()


def test_a_filter_and_search_without_a_noise_figure_are_named_at_the_start(tmp_path):
    """Both read [sensor] noise_std; at 0 they change nothing, and the station says so."""
    mission = mission_copy(MISSIONS / "faint-plume.toml", tmp_path / "quiet.toml",
                           sensor={"noise_std": 0.0}, run={"duration": 20.0, "hold": 0.0})
    run = fleet_run(mission, tmp_path / "runs", "--base-port", str(free_base_port(5)))
    assert run.returncode in (0, 1), run.stdout + run.stderr
    assert ("[control] filter = 'kalman' and search = 'square' need the readings' noise, but "
            "[sensor] noise_std is 0") in run.stderr
    assert "searching" not in run.stderr
