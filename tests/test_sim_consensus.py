"""`fleet sim` with each robot its own m_d by consensus (fleet.core.consensus on the sampled law,
issue 22): with everyone in range and enough rounds it is the central law; the flags reach it."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from e2e_util import MISSIONS, fleet

import fleet as api
from fleet.core.consensus import CommsConfig
from fleet.errors import MissionError
from fleet.mission.check import parse_mission

PAPER = MISSIONS / "paper-sim.toml"


def reached(result, eps: str = "1") -> float:
    return result.summaries["unicycle"]["epsilon"][eps]["reached"]


@pytest.fixture(scope="module")
def paper():
    return api.load_mission(PAPER).replace({"sim.dynamics": "unicycle"})


@pytest.mark.slow
def test_everyone_in_range_at_50_rounds_flies_the_central_law(paper):
    """The paper's setup on the same 60 swarms: the reach within 1 percentage point, and every
    robot's own direction within 1 degree of the central one after the first second."""
    central = api.simulate(paper, swarms=60, sampled=True)
    own = api.simulate(paper, swarms=60, comms=CommsConfig(model="all", rounds=50))
    assert abs(reached(own) - reached(central)) <= 0.01 + 1e-9
    worst = own.summaries["unicycle"]["consensus"]["worst_angle_deg"]["max"]
    assert worst < 1.0
    np.testing.assert_array_less(np.degrees(own.results["unicycle"].consensus["worst_angle"]), 1.0)
    assert own.summaries["unicycle"]["consensus"]["split"]["swarms"] == 0.0  # everyone hears all


def test_the_flags_reach_the_simulator_and_a_bad_one_is_one_line(tmp_path):
    proc = fleet("sim", str(PAPER), "--swarms", "4", "--dynamics", "unicycle", "--duration",
                 "20", "--estimation", "consensus", "--comms-model", "knn", "--k", "2",
                 "--rounds", "5", "--comms-loss", "0.1", "--no-plots", "--out", "out",
                 cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "each its own m_d by consensus with the 2 nearest, 5 rounds a tick" in proc.stdout
    sampled = json.loads((tmp_path / "out" / "summary.json").read_text())["sampled"]
    assert sampled["estimation"] == "consensus"
    assert sampled["comms"] == {"model": "knn", "range": None, "k": 2, "rounds": 5,
                                "loss": 0.1, "step": 0.0, "warm": True}
    bad = fleet("sim", str(PAPER), "--estimation", "consensus", "--comms-loss", "1.5",
                "--no-plots", cwd=tmp_path)
    assert bad.returncode == 2 and "comms loss 1.5" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1 and "Traceback" not in bad.stderr


def test_a_mission_asks_for_consensus_with_its_comms_table_and_the_flags_override_it():
    mission = api.load_mission(PAPER).replace(
        {"control.estimation": "consensus", "comms.model": "range", "comms.range": 3.0,
         "comms.rounds": 8, "sim.dynamics": "unicycle"})
    run = api.simulate(mission, swarms=3, duration=5.0)
    assert run.experiment.law.comms.model == "range" and run.experiment.law.comms.range == 3.0
    assert "consensus" in run.summaries["unicycle"]
    central = api.simulate(mission, swarms=3, duration=5.0, comms=False)
    assert central.experiment.law is None or central.experiment.law.comms is None


@pytest.mark.parametrize(("extra", "message"), [
    ('[comms]\nmodel = "range"\n', "[comms] range: model 'range' needs the metres"),
    ('[comms]\nloss = 1.0\n', "[comms] loss"),
    ('[control]\nestimation = "consensus"\nfilter = "kalman"\n', "takes no filter, search"),
    ('[control]\nestimation = "consensus"\nfeed_forward = "estimate"\n', "or feed_forward"),
])
def test_a_bad_comms_table_is_one_line_naming_the_key(extra, message):
    with pytest.raises(MissionError, match=re.escape(message)):
        parse_mission('[field]\nkind = "gaussian"\nstd = 10.0\n' + extra)
