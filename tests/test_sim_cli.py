"""`fleet sim` as a user runs it: a real process, a mission file, files on disk."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

SMALL = """
name = "small-sim"
[field]
kind = "gaussian"
std = 10.0
[control]
k_gamma = 1.0
speed = 1.0
[run]
duration = 40.0
[sim]
swarms = 12
dynamics = "both"
dt = 0.1
centroid_std = 10.0
radius = [0.5, 2.0]
epsilons = [1.0, 2.0]
k_gamma_compare = [0.5, 4.0]
"""


def fleet_sim(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "fleet.cli", "sim", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.slow
def test_sim_writes_table_summary_and_the_four_figures(tmp_path):
    mission = tmp_path / "small.toml"
    mission.write_text(SMALL)
    out = tmp_path / "out"
    proc = fleet_sim(str(mission), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "unicycle" in proc.stdout and "free" in proc.stdout and "ratio" in proc.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["mission"] == "small-sim" and summary["swarms"] == 12
    uni = summary["dynamics"]["unicycle"]
    assert set(uni["epsilon"]) == {"1", "2"}
    assert 0.0 <= uni["epsilon"]["1"]["reached"] <= 1.0
    assert uni["deformation"]["max"] <= summary["deformation_bound"]
    for name in ("fig3-free.png", "fig4-degenerate.png", "fig5-unicycle.png", "fig6-gain.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_flags_override_the_mission_and_no_plots_skips_figures(tmp_path):
    out = tmp_path / "out"
    proc = fleet_sim("--swarms", "5", "--dynamics", "unicycle", "--duration", "20",
                     "--k-gamma", "2", "--speed", "1.5", "--epsilon", "3", "--dt", "0.1",
                     "--seed", "4", "--no-plots", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["dynamics"]) == ["unicycle"]
    assert summary["k_gamma"] == 2.0 and summary["speed"] == 1.5 and summary["epsilons"] == [3.0]
    assert not list(out.glob("*.png"))


@pytest.mark.parametrize("args, needle", [
    (["--swarms", "0"], "--swarms"),
    (["--speed", "-1"], "--speed"),
    (["--k-gamma", "0"], "--k-gamma"),
    (["--epsilon", "-2"], "--epsilon"),
    (["--duration", "nan"], "--duration"),
    (["--dynamics", "rocket"], "--dynamics"),
    (["--swarms", "many"], "--swarms"),
    (["no/such/mission.toml"], "no such mission file"),
])
def test_bad_arguments_exit_2_with_one_line(args, needle, tmp_path):
    proc = fleet_sim(*args, "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr


@pytest.mark.parametrize("edit, needle", [
    (("swarms = 12", "swarms = 12\nwarp = 9"), "warp"),
    (("swarms = 12", "swarms = \"twelve\""), "[sim] swarms"),
    (("speed = 1.0", "speed = -1.0"), "[control] speed"),
    (("[sim]", "[sim]\nrobots = 2"), "[sim] robots"),
])
def test_bad_missions_exit_2_with_one_line_naming_the_key(edit, needle, tmp_path):
    mission = tmp_path / "bad.toml"
    mission.write_text(SMALL.replace(*edit))
    proc = fleet_sim(str(mission), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "bad.toml" in lines[0], proc.stderr


@pytest.mark.slow
def test_outages_add_a_row_and_their_summary(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    out = tmp_path / "out"
    proc = fleet_sim(str(path), "--out", str(out), "--no-plots", "--dynamics", "unicycle",
                     "--outage", "2:5:15", "--outage", "3:0:10", "--rejoin", "immediate")
    assert proc.returncode == 0, proc.stderr
    assert "outages/immediate" in proc.stdout
    summary = json.loads((out / "summary.json").read_text())["dynamics"]["outages"]
    assert summary["rejoin"] == "immediate" and summary["swarms"] == 12
    assert summary["outages"][0] == {"robot": 2, "start": 5.0, "end": 15.0}


@pytest.mark.parametrize("outage", ["9:0:5", "2:5:1", "two:1", "2"])
def test_a_bad_outage_is_one_line_naming_it(outage):
    proc = fleet_sim("--swarms", "3", "--outage", outage, "--no-plots")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert f"--outage {outage!r}" in proc.stderr


def test_a_reader_that_goes_away_stops_the_command_quietly(tmp_path):
    """`fleet sim ... | head -1`: before, the closed pipe ended in a BrokenPipeError traceback."""
    # unbuffered, so the table reaches us at once; the figures take a second more, and then
    # the last line is written to the closed pipe
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg", PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "fleet.cli", "sim", "--swarms", "5",
                             "--duration", "5", "--out", str(tmp_path / "o")],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().startswith("dynamics")
    proc.stdout.close()  # what `head -1` does after its line
    _, err = proc.communicate(timeout=60)
    assert "Traceback" not in err and "BrokenPipe" not in err
    assert proc.returncode == 141  # the last line met the closed pipe: 128 + SIGPIPE
