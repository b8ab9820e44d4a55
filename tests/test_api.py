"""The Python API (fleet.api, importable from `fleet`): missions varied in Python, the offline
experiment, and a flight and its replay, against what the commands give."""

from __future__ import annotations

import json
import sys

import pytest
from e2e_util import MISSIONS, fleet

import fleet as api
from fleet.errors import MissionError


def test_a_mission_variant_is_validated_like_a_file_and_keeps_its_text():
    base = api.load_mission(MISSIONS / "gaussian-5.toml")
    variant = base.replace({"control.k_gamma": 1.0, "name": "fast"}, swarm={"count": 7})
    assert (variant.name, variant.control.k_gamma, variant.swarm.count) == ("fast", 1.0, 7)
    assert (base.name, base.control.k_gamma, base.swarm.count) == ("gaussian-5", 0.5, 5)
    # run.json keeps the text: re-read, it is the same variant (a replay recomputes with it)
    again = api.parse_mission(variant.text, variant.path)
    assert (again.control, again.swarm, again.field) == (variant.control, variant.swarm,
                                                         variant.field)
    with pytest.raises(MissionError, match=r"\[control\] k_gama: unknown key"):
        base.replace({"control.k_gama": 1.0})
    with pytest.raises(MissionError, match=r"\[swarm\] count"):
        base.replace(swarm={"count": 1001})


@pytest.mark.slow
def test_simulate_is_what_fleet_sim_computes_and_repeats_with_its_seed(tmp_path):
    paper = api.load_mission(MISSIONS / "paper-sim.toml")
    one = api.simulate(paper, swarms=24, seed=3, duration=100.0)
    two = api.simulate(paper, swarms=24, seed=3, duration=100.0)
    out = tmp_path / "sim"
    cli = fleet("sim", str(MISSIONS / "paper-sim.toml"), "--swarms", "24", "--seed", "3",
                "--duration", "100", "--no-plots", "--out", str(out), cwd=tmp_path)
    assert cli.returncode == 0, cli.stderr
    written = json.loads((out / "summary.json").read_text())

    def steady(summaries: dict) -> dict:  # all but how long each took
        return {k: {f: v for f, v in s.items() if f != "seconds"} for k, s in summaries.items()}

    assert steady(one.summaries) == steady(two.summaries)
    assert steady(one.summary()["dynamics"]) == steady(written["dynamics"])
    table = one.table.splitlines()
    assert table == cli.stdout.splitlines()[:len(table)]  # what fleet sim printed first
    assert one.positions.shape == (24, paper.sim.robots, 2)


def test_simulate_loads_neither_the_link_nor_rerun():
    import subprocess

    code = ("import sys, fleet; from fleet.api.studies import simulate, experiment_for; "
            "simulate(experiment_for(swarms=3, duration=1.0)); "
            "print('rerun' in sys.modules, 'fleet.link.link' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=MISSIONS.parent)
    assert out.stdout.split() == ["False", "False"], out.stderr


@pytest.mark.e2e
@pytest.mark.slow
def test_fly_and_replay_are_what_fleet_run_and_fleet_replay_do(tmp_path):
    from fakes.ports import free_base_port

    mission = api.load_mission(MISSIONS / "gaussian-5.toml").replace(
        {"vehicles.base_port": free_base_port(5), "run.hold": 5.0})
    events = []
    run = api.fly(mission, out=tmp_path / "runs", on_event=events.append)
    assert run.converged and run.tlog.exists() and run.recording.exists()
    manifest = json.loads((run.folder / "run.json").read_text())
    assert manifest["summary"] == json.loads(json.dumps(run.summary.as_dict()))
    assert any(" admitted after " in e.text for e in events)
    from fleet.api import replay

    replayed = replay(run.tlog)
    assert replayed.summary.vehicles == [1, 2, 3, 4, 5]
    assert (run.folder / "session.replay.rrd").exists()


def test_fleet_replay_is_the_api_function_not_a_package():
    """The package that replays logs is fleet.playback, so importing it never hides the API's
    replay (it did while the package was fleet.replay)."""
    import fleet.playback.session  # noqa: F401

    assert api.replay is api.api.replay and callable(api.replay)
    assert "replay" in api.__all__
