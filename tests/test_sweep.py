"""`fleet sweep` and `fleet.sweep`: the sweep file, its cells on a real Dask cluster (local, or a
scheduler and a worker started by hand on 127.0.0.1), failures as data, and resuming after
Ctrl-C, checked against direct `fleet.simulate` and `fleet.fly` calls."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from e2e_util import MISSIONS, ROOT, fleet

import fleet as api
from fleet.errors import FleetError
from fleet.study.cells import run_cell
from fleet.study.plan import load_sweep

TINY = """\
[sweep]
name = "tiny"
mode = "sim"
mission = "{paper}"
swarms = 12
seeds = [1, 2]
format = "{fmt}"

[fixed]
"sim.dynamics" = "unicycle"
"run.duration" = {duration}
"sim.integrator" = "rk4"

[axes]
"control.k_gamma" = [0.5, 1.0]

[variants.drop]
none = {{}}
lost = {{ "sim.outages" = ["2:15"] }}
"""


def tiny(tmp_path: Path, fmt: str = "csv", duration: float = 60.0) -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY.format(paper=MISSIONS / "paper-sim.toml", fmt=fmt, duration=duration))
    return path


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return path


def test_the_cells_are_the_product_of_axes_variants_and_seeds_in_the_files_order(tmp_path):
    plan = load_sweep(tiny(tmp_path))
    assert plan.axes == ("control.k_gamma", "drop", "seed")
    assert len(plan.cells) == 8
    assert [c.values["seed"] for c in plan.cells[:2]] == [1, 2]
    assert [(c.values["control.k_gamma"], c.values["drop"]) for c in plan.cells[::2]] == [
        (0.5, "none"), (0.5, "lost"), (1.0, "none"), (1.0, "lost")]
    first = api.parse_mission(plan.cells[0].text)
    assert (first.control.k_gamma, first.sim.seed, first.sim.swarms) == (0.5, 1, 12)
    assert (first.sim.dynamics, first.run.duration) == ("unicycle", 60.0)  # [fixed]
    assert plan.cells[2].outages == ("2:15",) and plan.cells[0].outages == ()
    assert len({c.key for c in plan.cells}) == 8  # every cell its own key ...
    assert [c.key for c in load_sweep(tiny(tmp_path)).cells] == [c.key for c in plan.cells]


def test_in_sim_mode_the_swarms_size_follows_swarm_count(tmp_path):
    plan = load_sweep(write(tmp_path, '[sweep]\n[axes]\n"swarm.count" = [3, 7]\n'))
    assert [api.parse_mission(c.text).sim.robots for c in plan.cells] == [3, 7]
    assert plan.base.field["std"] == 10.0  # no mission: the paper's Gaussian


@pytest.mark.parametrize("text, message", [
    ('[sweep]\nmode = "batch"\n', r"sweep.toml: \[sweep\] mode: expected one of"),
    ('[sweep]\nspeed = 1\n', r"sweep.toml: \[sweep\] speed: unknown key"),
    ('[axes]\n"control.k_gama" = [1.0]\n', r"sweep.toml: cell 1 \(control.k_gama = 1.0\): "
     r".*\[control\] k_gama: unknown key"),
    ('[axes]\n"control.k_gamma" = [1.0, -1.0]\n', r"cell 2 \(control.k_gamma = -1.0\)"),
    ('[axes]\n"control.k_gamma" = 1.0\n', r"\[axes\] control.k_gamma: expected a non-empty"),
    ('[sweep]\nmode = "live"\n', r"\[sweep\] mission: a live sweep needs a base mission"),
    ('[sweep]\nheatmap = ["a", "b"]\n[axes]\n"control.k_gamma" = [1.0]\n"sim.robots" = [3]\n',
     r"\[sweep\] heatmap: expected two different axes"),
    ('[variants.drop]\nlost = { "sim.outages" = ["9:10"] }\n', r"sim.outages '9:10'"),
    ('[sweep\n', r"sweep.toml: not valid TOML"),
])
def test_a_bad_sweep_file_is_one_line_naming_the_file_and_the_key(tmp_path, text, message):
    with pytest.raises(FleetError, match=message) as caught:
        load_sweep(write(tmp_path, text))
    assert "\n" not in str(caught.value)


def test_a_bad_sweep_file_exits_2_with_one_line_and_no_traceback(tmp_path):
    path = write(tmp_path, '[axes]\n"control.k_gamma" = [0.0]\n')
    proc = fleet("sweep", str(path), cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert "sweep.toml: cell 1 (control.k_gamma = 0.0)" in proc.stderr


@pytest.mark.slow
def test_a_sim_sweep_on_a_local_cluster_is_what_simulate_gives_cell_by_cell(tmp_path):
    with open(os.devnull, "w") as quiet:
        result = api.sweep(tiny(tmp_path, fmt="parquet"), tmp_path / "out", workers=2,
                           stream=quiet)
    assert result.computed == 8 and {r["status"] for r in result.results.values()} == {"done"}
    import pyarrow.parquet as pq

    swarms = pq.read_table(tmp_path / "out" / "swarms.parquet").to_pylist()
    base = api.load_mission(MISSIONS / "paper-sim.toml")
    for cell in result.sweep.cells:
        from fleet.sim.outages import Outage

        outages = (Outage(1, 15.0),) if cell.outages else ()
        direct = api.simulate(base.replace({"control.k_gamma": cell.values["control.k_gamma"],
                                            "sim.dynamics": "unicycle", "run.duration": 60.0,
                                            "sim.integrator": "rk4"}),
                              swarms=12, seed=cell.values["seed"], outages=outages)
        dyn = "outages" if outages else "unicycle"
        stats = direct.results[dyn].stats
        mine = [r for r in swarms if r["cell"] == cell.index + 1 and r["dynamics"] == dyn]
        assert [r["time@1"] for r in mine] == [
            None if t != t else float(t) for t in stats.first_time[:, 0]]
        assert [r["final_distance"] for r in mine] == stats.final_distance.tolist()
        row = next(r for r in result.rows if r["cell"] == cell.index + 1 and
                   r["dynamics"] == dyn)
        assert row["reached@1"] == direct.summaries[dyn]["epsilon"]["1"]["reached"]
    assert (tmp_path / "out" / "heatmap.png").stat().st_size > 10_000
    assert "reached 1 m" in result.table and "median time ratio" in result.table


def live_sweep(tmp_path: Path, held: list) -> Path:
    for _ in range(3):  # ports nobody answers on, held until the test ends
        held.append(socket.socket(socket.AF_INET, socket.SOCK_DGRAM))
        held[-1].bind(("127.0.0.1", 0))
    dead = ", ".join(f'"udpout:127.0.0.1:{s.getsockname()[1]}"' for s in held)
    return write(tmp_path, f"""\
[sweep]
name = "live"
mode = "live"
mission = "{MISSIONS / 'gaussian-5.toml'}"
heatmap = ["run", "seed"]
seeds = [3]

[axes]
"run.hold" = [5.0]

[variants.run]
full = {{}}
short = {{ "run.duration" = 8.0 }}
[variants.run.nobody]
"vehicles.kind" = "endpoints"
"vehicles.endpoints" = [{dead}]
"vehicles.wait" = 1.0
"swarm.count" = 3
""")


@pytest.mark.e2e
@pytest.mark.slow
def test_a_live_sweep_flies_each_cell_as_fly_does_and_keeps_failures_as_data(tmp_path):
    import pyarrow.parquet as pq

    from fakes.ports import free_base_port

    held: list = []
    path = live_sweep(tmp_path, held)
    out = tmp_path / "out"
    proc = fleet("sweep", str(path), "--workers", "2", "--out", str(out), cwd=tmp_path,
                 timeout=300)
    assert proc.returncode == 1, proc.stderr  # a cell crashed: the exit status says so
    rows = {r["run"]: r for r in pq.read_table(out / "cells.parquet").to_pylist()}
    assert rows["full"]["status"] == "converged" and rows["full"]["converged"]
    assert rows["short"]["status"] == "failed"  # no convergence in 8 s: a result, kept
    assert not rows["short"]["converged"] and rows["short"]["duration"] < 10
    assert rows["nobody"]["status"] == "crashed"
    assert "only 0 of 3 vehicles answered" in rows["nobody"]["error"]
    assert "crashed" in proc.stderr and "0 cached, 3 to run" in proc.stderr
    # the same cells flown directly, same mission text and seed: the same start and verdict
    cells = load_sweep(path).cells
    direct = api.fly(api.parse_mission(cells[0].text), out=tmp_path / "direct",
                     base_port=free_base_port(5))
    swept = json.loads((Path(rows["full"]["folder"]) / "run.json").read_text())
    flown = json.loads((direct.folder / "run.json").read_text())
    assert swept["mission_text"] == flown["mission_text"] and swept["seeds"] == flown["seeds"]
    assert direct.converged == rows["full"]["converged"]
    assert abs(direct.summary.time_to_source - rows["full"]["time_to_source"]) < 5.0
    with pytest.raises(FleetError) as caught:
        api.fly(api.parse_mission(cells[2].text), out=tmp_path / "direct")
    assert str(caught.value) == rows["nobody"]["error"]
    # finished cells come from the cache, the crashed one is tried again
    again = fleet("sweep", str(path), "--workers", "1", "--out", str(out), cwd=tmp_path,
                  timeout=120)
    assert "3 cells, 2 cached, 1 to run" in again.stderr, again.stderr
    for s in held:
        s.close()


def test_a_cell_that_raises_is_recorded_with_its_error_line(tmp_path):
    cell = load_sweep(live_sweep(tmp_path, [])).cells[0]
    (tmp_path / "file").write_text("")
    result = run_cell(cell, str(tmp_path / "file" / "runs"))  # no folder can be made there
    assert result["status"] == "crashed" and result["rows"] == []
    assert result["error"].startswith("cannot create the run folder in "), result
    assert "\n" not in result["error"]
    # an error fleet has no words for is named by its type, on one line too
    from dataclasses import replace

    result = run_cell(replace(cell, text=None), str(tmp_path / "runs"))
    assert result["status"] == "crashed" and result["error"].startswith("AttributeError: ")


ENDLESS = """\
[sweep]
name = "endless"
mode = "sim"
mission = "{paper}"
swarms = 4
seeds = [1, 2]
format = "csv"

[fixed]
"sim.dynamics" = "unicycle"
"sim.integrator" = "rk4"

[axes]
"run.duration" = [20.0, 1e6]
"control.k_gamma" = [0.5, 1.0]
"""


def sweep_until(path: Path, out: Path, cached: int) -> tuple[subprocess.Popen, str]:
    """Start `fleet sweep PATH --workers 0 --out OUT`, wait until `cached` cells are in the
    cache (evidence of where it is), then press Ctrl-C; returns the process and its stderr."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "fleet.cli", "sweep", str(path),
                             "--workers", "0", "--out", str(out)], cwd=path.parent, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 600  # only so that a broken sweep fails instead of hanging
    while len(list(out.glob("cache/*.json"))) < cached:
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise AssertionError(f"the sweep stopped short of {cached} cached cells: "
                                 f"{proc.communicate()[1]}")
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return proc, err


@pytest.mark.slow
def test_an_interrupted_sweep_recomputes_only_its_unfinished_cells(tmp_path):
    """Cells run in the file's order (workers 0): four of 20 s, then four of a million seconds,
    which no sweep here finishes. So Ctrl-C after the first cached cell lands before the end
    however busy the machine is, and so does the second Ctrl-C, once the resumed sweep has
    cached all four short cells."""
    path = tmp_path / "endless.toml"
    path.write_text(ENDLESS.format(paper=MISSIONS / "paper-sim.toml"))
    out = tmp_path / "out"
    proc, err = sweep_until(path, out, cached=1)
    assert proc.returncode == 130, err
    done = {p.name: p.stat().st_mtime_ns for p in out.glob("cache/*.json")}
    assert 1 <= len(done) <= 4, err
    assert f"interrupted: {len(done)} of 8 cells done" in err
    assert (out / "cells.csv").exists()  # what finished is in the tables already
    again, err = sweep_until(path, out, cached=4)
    assert again.returncode == 130, err
    assert f"8 cells, {len(done)} cached, {8 - len(done)} to run" in err
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("cache/*.json")
            if p.name in done} == done  # the finished cells were not recomputed
    assert len(list(out.glob("cache/*.json"))) == 4
    assert "interrupted: 4 of 8 cells done" in err


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_a_sweep_runs_on_a_scheduler_and_worker_started_by_hand(tmp_path):
    port = free_tcp_port()
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    scheduler = subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", str(port),
                                  "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
    worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker",
                               f"tcp://127.0.0.1:{port}", "--nthreads", "1", "--no-dashboard",
                               "--host", "127.0.0.1"], env=env, cwd=tmp_path,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        path = tiny(tmp_path, duration=30.0)
        proc = fleet("sweep", str(path), "--scheduler", f"tcp://127.0.0.1:{port}", "--out",
                     str(tmp_path / "remote"), cwd=tmp_path, timeout=180)
        assert proc.returncode == 0, proc.stderr
        assert f"on tcp://127.0.0.1:{port}" in proc.stderr
    finally:
        for p in (worker, scheduler):
            p.terminate()
            p.wait(timeout=30)
    local = fleet("sweep", str(path), "--workers", "0", "--out", str(tmp_path / "here"),
                  cwd=tmp_path)
    assert local.returncode == 0, local.stderr
    assert (tmp_path / "remote" / "swarms.csv").read_text() == (
        tmp_path / "here" / "swarms.csv").read_text()
