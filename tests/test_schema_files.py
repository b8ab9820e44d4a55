"""Every file kind the commands read, mission, grid, sweep and run.json, has one schema checked
before anything runs: a bad file is refused with exit 2 and one line naming the file and the key
(and the value), never a traceback, a hang, a silent default or a write outside the output
folder. Each test is one kind of file a hostile new user fed the commands."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fleet.errors import FleetError, MissionError
from fleet.mission.check import parse_mission
from fleet.playback.session import recorded_mission
from fleet.study.plan import load_sweep

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"
BASE = (MISSIONS / "gaussian-5.toml").read_text()
FIELD = 'kind = "gaussian"\npeak = 1.0\ncentre = [800.0, 600.0]\nstd = 400.0'
SIM = (MISSIONS / "paper-sim.toml").read_text()
DEEP = "x = " + "[" * 30000 + "]" * 30000 + "\n"


def fleet(*args: str, cwd: Path, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """The real CLI in a subprocess, bounded: a hang fails the test instead of the suite."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "fleet.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def refused(proc: subprocess.CompletedProcess, *words: str) -> str:
    """Assert exit 2 with one stderr line holding every one of `words`; that line."""
    line = proc.stderr.strip()
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert "\n" not in line and "Traceback" not in line, line
    for word in words:
        assert word in line, (word, line)
    return line


def field(text: str) -> str:
    return BASE.replace(FIELD, text)


# -- values of the wrong type: types before ranges, and bool is not a number --------------------

@pytest.mark.parametrize(("table", "message"), [
    ('kind = "gaussian"\ncentre = "12"', r"\[field\] centre: expected \[east, north\].*'12'"),
    ('kind = "gaussian"\npeak = "1.0"', r"\[field\] peak: expected a number, got '1.0'"),
    ('kind = "gaussian"\nstd = true', r"\[field\] std: expected a number, got true"),
    ('kind = ["gaussian"]', r"\[field\] kind: expected one of .*got \['gaussian'\]"),
    ('kind = "gaussian"\ncentre = [true, 0]', r"\[field\] centre: expected \[east, north\]"),
    ('kind = "gaussian"\ncovariance = [["1", 0], [0, 1]]', r"\[field\] covariance: expected a "
     r"2x2 matrix"),
    ('kind = "quadratic"\nmatrix = [[true, 0], [0, 1]]', r"\[field\] matrix: expected a 2x2"),
    ('kind = "gaussian_sum"\ncomponents = [{ peak = "2" }]',
     r"\[field\] components\[0\]\.peak: expected a number, got '2'"),
    ('kind = "gaussian_sum"\ncomponents = ["a"]', r"\[field\] components\[0\]: expected a table"),
    ('kind = "grid"\npath = 5\nextent = [0, 1, 0, 1]', r"\[field\] path: expected a file name"),
    ('kind = "grid"\npath = "g.npy"\nextent = ["0", 1, 0, 1]', r"\[field\] extent: expected"),
    ('kind = "grid"\npath = "g.npy"\nextent = [0, 1, 0, 1]\nfill = true',
     r"\[field\] fill: expected a number, got true"),
])
def test_field_values_of_the_wrong_type_are_refused_naming_the_key(table, message):
    with pytest.raises(MissionError, match=message) as caught:
        parse_mission(field(table), Path("m.toml"))
    assert str(caught.value).startswith("m.toml: ") and "\n" not in str(caught.value)


def test_a_list_as_the_field_kind_exits_2_naming_the_key(tmp_path):
    (tmp_path / "m.toml").write_text(field('kind = ["gaussian"]'))
    refused(fleet("sim", "m.toml", "--no-plots", cwd=tmp_path), "m.toml", "[field] kind",
            "['gaussian']")


# -- the sweep file's own keys ------------------------------------------------------------------

AXES = '[axes]\n"control.k_gamma" = [0.5, 1.0]\n"sim.robots" = [3, 5]\n'


@pytest.mark.parametrize(("head", "message"), [
    ('epsilon = "one"', r"\[sweep\] epsilon: expected a number, got 'one'"),
    ("epsilon = true", r"\[sweep\] epsilon: expected a number, got true"),
    ("heatmap = 5", r"\[sweep\] heatmap: expected a list of two axis names, got 5"),
    ("heatmap = [1, 2]", r"\[sweep\] heatmap: expected a list of two axis names"),
    ("name = 5", r"\[sweep\] name: expected a string, got 5"),
    ("mission = 5", r"\[sweep\] mission: expected a file name, got 5"),
    ("mode = []", r"\[sweep\] mode: expected one of sim, live, got \[\]"),
    ("format = 1", r"\[sweep\] format: expected one of parquet, csv, got 1"),
    ('mission = "/dev/zero"', r"/dev/zero: not a regular file"),
])
def test_the_sweep_files_own_keys_are_checked(tmp_path, head, message):
    (tmp_path / "s.toml").write_text(f"[sweep]\n{head}\n{AXES}")
    with pytest.raises(FleetError, match=message) as caught:
        load_sweep(tmp_path / "s.toml")
    assert "\n" not in str(caught.value)


def test_a_word_as_the_sweeps_epsilon_exits_2_naming_the_key(tmp_path):
    (tmp_path / "s.toml").write_text(f'[sweep]\nepsilon = "one"\n{AXES}')
    refused(fleet("sweep", "s.toml", "--workers", "0", cwd=tmp_path), "s.toml",
            "[sweep] epsilon", "'one'")
    assert not (tmp_path / "runs").exists()


# -- run.json as replay reads it ----------------------------------------------------------------

@pytest.mark.parametrize(("manifest", "message"), [
    ({"mission_text": 123}, r"run.json: mission_text: expected the mission's TOML text, got 123"),
    ({"mission_text": SIM, "mission_file": 5},
     r"run.json: mission_file: expected a file name or null, got 5"),
    ({"mission_text": SIM, "mission_file": "a\0b"}, r"run.json: mission_file: expected a file"),
    ([SIM], r"run.json: expected a JSON object"),
    ({}, r"run.json: mission_text: missing"),
    ({"mission_text": "[field]\nkind = 5\n"}, r"run.json: mission_text: .*\[field\] kind"),
])
def test_replay_checks_every_field_it_reads_from_run_json(tmp_path, manifest, message):
    (tmp_path / "run.json").write_text(json.dumps(manifest))
    with pytest.raises(FleetError, match=message) as caught:
        recorded_mission(tmp_path / "session.tlog", None)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize(("networks", "message"), [
    ([{"tlog": "../../../etc/x.tlog", "id_offset": 0}],
     r"networks\[0\]\.tlog: expected a .tlog file name in the run folder"),
    ([{"tlog": "session.tlog", "id_offset": "250"}],
     r"networks\[0\]\.id_offset: expected a whole number"),
    ([{"tlog": "session.tlog", "id_offset": True}], r"networks\[0\]\.id_offset: .*got true"),
    ("session.tlog", r"networks: expected a list"),
    (["session.tlog"], r"networks\[0\]: expected \{tlog, id_offset\}"),
])
def test_replay_reads_run_jsons_networks_only_as_files_in_the_run_folder(tmp_path, networks,
                                                                        message):
    from fleet.playback.session import log_sources

    (tmp_path / "run.json").write_text(json.dumps({"mission_text": SIM, "networks": networks}))
    with pytest.raises(MissionError, match=message):
        log_sources([tmp_path])
    with pytest.raises(MissionError, match=message):
        log_sources([tmp_path / "session.tlog"])


def test_a_number_as_run_jsons_mission_text_exits_2_naming_the_key(tmp_path):
    (tmp_path / "run.json").write_text('{"mission_text": 123}')
    refused(fleet("replay", "session.tlog", cwd=tmp_path), "run.json", "mission_text", "123")


def test_a_run_json_nested_too_deep_or_not_a_file_is_refused(tmp_path):
    (tmp_path / "run.json").write_text("[" * 100000 + "]" * 100000)
    refused(fleet("replay", "session.tlog", cwd=tmp_path), "run.json", "nested")
    (tmp_path / "run.json").unlink()
    os.mkfifo(tmp_path / "run.json")
    refused(fleet("replay", "session.tlog", cwd=tmp_path), "run.json", "not a regular file")


# -- paths that are not regular files, or have no end ------------------------------------------

def test_a_named_pipe_as_the_mission_sweep_or_grid_file_is_refused_not_waited_on(tmp_path):
    os.mkfifo(tmp_path / "pipe.toml")
    refused(fleet("run", "pipe.toml", cwd=tmp_path), "pipe.toml", "not a regular file")
    refused(fleet("sim", "pipe.toml", cwd=tmp_path), "pipe.toml", "not a regular file")
    refused(fleet("sweep", "pipe.toml", cwd=tmp_path), "pipe.toml", "not a regular file")
    os.mkfifo(tmp_path / "grid.npy")
    (tmp_path / "m.toml").write_text(field('kind = "grid"\npath = "grid.npy"\n'
                                           'extent = [0, 1000, 0, 1000]'))
    refused(fleet("sim", "m.toml", cwd=tmp_path), "grid.npy", "not a regular file")
    assert not (tmp_path / "runs").exists()


def test_a_folder_as_the_mission_is_refused(tmp_path):
    (tmp_path / "m.toml").mkdir()
    refused(fleet("sim", "m.toml", cwd=tmp_path), "m.toml", "not a regular file")


@pytest.mark.parametrize(("name", "command"), [("m.toml", "sim"), ("s.toml", "sweep"),
                                                ("g.csv", "sim"), ("g.npy", "sim")])
def test_a_file_over_its_size_cap_is_refused_naming_the_limit(tmp_path, name, command):
    with open(tmp_path / name, "wb") as fh:
        fh.truncate(600 * 2**20)  # sparse: as large as any cap, costing no disk
    named = name
    if name.startswith("g."):
        (tmp_path / "m.toml").write_text(field(f'kind = "grid"\npath = "{name}"\n'
                                               'extent = [0, 1000, 0, 1000]'))
        name = "m.toml"
    refused(fleet(command, name, cwd=tmp_path), named, "larger than", "MiB")


# -- names as paths ----------------------------------------------------------------------------

def test_a_sweep_named_as_a_path_stays_inside_its_output_folder(tmp_path):
    home = tmp_path / "a" / "b" / "c" / "d" / "e"
    home.mkdir(parents=True)
    (home / "s.toml").write_text('[sweep]\nname = "../../../../../escaped"\nswarms = 2\n'
                                 '[fixed]\n"run.duration" = 1.0\n"sim.dynamics" = "free"\n'
                                 '[axes]\n"control.k_gamma" = [1.0]\n')
    plan = load_sweep(home / "s.toml")
    assert "/" not in plan.name and not plan.name.startswith(".")
    proc = fleet("sweep", "s.toml", "--workers", "0", cwd=home, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert [p.name for p in tmp_path.iterdir()] == ["a"]
    assert not any(p.name.startswith("escaped") for p in tmp_path.rglob("*"))
    assert len(list((home / "runs").iterdir())) == 1


@pytest.mark.parametrize("name", ["a\0b", "../../up", "..", "a/b\\c:d\n", "x" * 300])
def test_a_mission_name_becomes_a_safe_file_name(name):
    mission = parse_mission(f"name = {json.dumps(name)}\n" + BASE.split("\n", 3)[3])
    assert mission.name and len(mission.name) <= 64
    assert not set(mission.name) & set("/\\\0\n:") and not mission.name.startswith(".")


# -- edges: empty, meaningless, too deep -------------------------------------------------------

def test_an_empty_list_of_epsilons_is_refused(tmp_path):
    (tmp_path / "m.toml").write_text(SIM.replace("epsilons = [1.0, 2.0]", "epsilons = []"))
    refused(fleet("sim", "m.toml", cwd=tmp_path), "m.toml", "[sim] epsilons")


def test_thirty_thousand_nested_arrays_are_refused(tmp_path):
    (tmp_path / "m.toml").write_text(DEEP + BASE)
    refused(fleet("sim", "m.toml", cwd=tmp_path), "m.toml", "nested")
    (tmp_path / "s.toml").write_text(DEEP)
    refused(fleet("sweep", "s.toml", cwd=tmp_path), "s.toml", "nested")
    for text in ("[axes]\n" + ".".join(["a"] * 30000) + " = [1]\n",
                 "x = {" + ".".join(["a"] * 30000) + " = 1}\n"):
        (tmp_path / "s.toml").write_text(text)  # tomllib alone takes 90 s on this one
        refused(fleet("sweep", "s.toml", cwd=tmp_path), "s.toml", "dotted key")


@pytest.mark.parametrize("text", ["", "# nothing\n", '[sweep]\nname = "x"\n', "[fixed]\n"])
def test_an_empty_or_meaningless_sweep_file_is_refused_with_a_minimal_one(tmp_path, text):
    (tmp_path / "s.toml").write_text(text)
    refused(fleet("sweep", "s.toml", cwd=tmp_path), "s.toml", "nothing to sweep",
            "a minimal sweep file")
    assert not (tmp_path / "runs").exists()


def test_an_empty_mission_file_is_refused_with_a_minimal_one(tmp_path):
    (tmp_path / "m.toml").write_text("")
    refused(fleet("sim", "m.toml", cwd=tmp_path), "m.toml", "a minimal mission")


# -- what only the link used to find (exit 3): now at load, exit 2 -----------------------------

def endpoints(*specs: str, more: str = "") -> str:
    head = BASE[:BASE.index("[vehicles]")] + BASE[BASE.index("[sensor]"):]
    return head + f'\n[vehicles]\nkind = "endpoints"\nendpoints = {json.dumps(list(specs))}\n' \
                  + more


@pytest.mark.parametrize(("text", "message"), [
    (endpoints("udpout:127.0.0.1:14560", "udpout:127.0.0.1:14570", "udpout:127.0.0.1:14580",
               "udpout:127.0.0.1:14590", more="sysids = [1, 2, 3]\n"),
     r"\[vehicles\] sysids: names 3 system ids for 4 endpoints"),
    (endpoints("udpout:localhost:14560", "udpout:127.0.0.1:14570", "udpout:127.0.0.1:14560"),
     r"endpoints\[2\]: 'udpout:127.0.0.1:14560' is the same endpoint as \[vehicles\] "
     r"endpoints\[0\]"),
    (endpoints("udpout:127.0.0.1:14560", "udpout:127.1:14560", "udpout:127.0.0.1:14580"),
     r"endpoints\[1\]: 'udpout:127.1:14560' is the same endpoint"),
    (endpoints(*(f"udpout:127.0.0.1:{20000 + 10 * i}" for i in range(255))),
     r"\[vehicles\] endpoints: 255 endpoints of one aircraft each, but a MAVLink network has "
     r"254"),
    (BASE.replace('kind = "fake"', 'kind = "fake"\nsysids = [1, 2, 7]'),
     r"\[vehicles\] sysids\[2\]: the fakes this mission starts are system ids 1..5, got 7"),
    (BASE.replace('kind = "fake"', 'kind = "fake"\nsysids = [1, 2]'),
     r"\[vehicles\] sysids: names 2 system ids; the swarm needs at least 3"),
])
def test_what_only_the_link_found_is_refused_at_load(text, message):
    with pytest.raises(MissionError, match=message):
        parse_mission(text, Path("m.toml"))


def test_fakes_that_can_never_join_exit_2_before_any_run_folder(tmp_path):
    (tmp_path / "m.toml").write_text(BASE.replace('kind = "fake"',
                                                  'kind = "fake"\nsysids = [6, 7, 8]'))
    refused(fleet("run", "m.toml", "--out", "runs", cwd=tmp_path), "m.toml", "[vehicles] sysids")
    assert not (tmp_path / "runs").exists()


def test_a_grid_file_read_under_its_cap_still_flies(tmp_path):
    np.save(tmp_path / "g.npy", np.outer(np.arange(5.0), np.arange(5.0)))
    mission = parse_mission(field('kind = "grid"\npath = "g.npy"\nextent = [0, 1000, 0, 1000]'),
                            tmp_path / "m.toml")
    assert mission.field_model.value(np.array([[1000.0, 1000.0]]))[0] == pytest.approx(16.0)


def test_a_variant_is_checked_by_the_reader_that_built_its_mission():
    from fleet.mission.spec import Mission

    variant = parse_mission(BASE).replace({"control.k_gamma": 2.0})
    assert variant.control.k_gamma == 2.0 and variant.reader is parse_mission
    with pytest.raises(MissionError, match="built by hand"):
        Mission(name="x", path=None, field={"kind": "gaussian"}).replace({"run.hold": 1.0})


def test_the_sims_initial_swarms_and_the_sweeps_output_folder_are_refused_in_one_line(tmp_path):
    os.mkfifo(tmp_path / "pipe.npz")
    refused(fleet("sim", "--initial", "pipe.npz", cwd=tmp_path), "pipe.npz",
            "not a regular file")
    (tmp_path / "empty.npz").write_bytes(b"")
    refused(fleet("sim", "--initial", "empty.npz", cwd=tmp_path), "empty.npz")
    (tmp_path / "s.toml").write_text(f"[sweep]\nswarms = 2\n{AXES}")
    refused(fleet("sweep", "s.toml", "--out", "s.toml/out", "--workers", "0", cwd=tmp_path),
            "s.toml/out", "cannot create")


def test_a_sweeps_cache_that_is_no_cells_result_is_computed_again_not_waited_on(tmp_path):
    from fleet.study.results import cache_dir, cached

    (tmp_path / "s.toml").write_text(AXES)
    cells = load_sweep(tmp_path / "s.toml").cells
    cache_dir(tmp_path).mkdir()
    os.mkfifo(cache_dir(tmp_path) / f"{cells[0].key}.json")
    (cache_dir(tmp_path) / f"{cells[1].key}.json").write_text("[1, 2]")
    (cache_dir(tmp_path) / f"{cells[2].key}.json").write_text("[" * 100000)
    (cache_dir(tmp_path) / f"{cells[3].key}.json").write_text(json.dumps({"key": cells[3].key}))
    assert list(cached(tmp_path, cells)) == [cells[3].key]
