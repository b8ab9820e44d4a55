"""The same 16-cell sim sweep serial (this process, no Dask) against a local Dask cluster.

The cells are missions/sweep-gains.toml's k_gamma x robots grid at a reduced swarm count, so
that one run stays short; each run writes to its own fresh folder (no cache). Runs alternate,
serial then cluster, `--repeats` times; prints every run, the medians and their ratio (the
cluster's wall time includes starting it), and the per-task overhead: the same 16 cells with
one swarm of one second each, on the cluster, in ms per cell (start-up excluded) against the
serial figure.

    python bench/sweep_scale.py [--swarms 200] [--workers 2] [--repeats 3]
"""

from __future__ import annotations

import argparse
import io
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fleet.study.plan import parse_sweep  # noqa: E402
from fleet.study.runner import sweep  # noqa: E402

GRID = {"control.k_gamma": [0.2, 0.5, 1.0, 2.0], "sim.robots": [3, 5, 10, 20]}


def plan(swarms: int, duration: float | None = None):
    fixed = {"sim.dynamics": "unicycle"} | ({"run.duration": duration} if duration else {})
    data = {"sweep": {"name": "scale", "mode": "sim", "swarms": swarms, "format": "csv",
                      "mission": str(ROOT / "missions" / "paper-sim.toml")},
            "fixed": fixed, "axes": GRID}
    return parse_sweep(data, ROOT / "bench" / "sweep-scale.toml")


def timed(the_plan, workers: int) -> tuple[float, list[float]]:
    """Wall seconds of one sweep into a fresh folder, and the seconds of each cell."""
    with tempfile.TemporaryDirectory(prefix="sweep-scale-") as tmp:
        started = time.perf_counter()
        result = sweep(the_plan, Path(tmp), workers=workers, stream=io.StringIO())
        wall = time.perf_counter() - started
    assert result.computed == len(the_plan.cells), "a cell came from a cache"
    return wall, [r["seconds"] for r in result.results.values()]


def cluster_overhead(the_plan, workers: int) -> float:
    """ms per cell of trivial cells on a running cluster: the sweep's wall time minus what the
    cells themselves took (spread over the workers), start-up excluded."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster, \
            tempfile.TemporaryDirectory(prefix="sweep-scale-") as tmp:
        started = time.perf_counter()
        result = sweep(the_plan, Path(tmp), scheduler=cluster.scheduler_address,
                       stream=io.StringIO())
        wall = time.perf_counter() - started
    work = sum(r["seconds"] for r in result.results.values()) / workers
    return 1000 * (wall - work) / len(the_plan.cells)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--swarms", type=int, default=200, help="swarms a cell")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    heavy, trivial = plan(args.swarms), plan(1, duration=1.0)
    print(f"16 sim cells ({args.swarms} swarms of 3-20 unicycles, 300 s each), serial vs a "
          f"local cluster of {args.workers} workers, {args.repeats} runs each, alternating")
    serial, cluster = [], []
    for k in range(args.repeats):
        wall, cells = timed(heavy, 0)
        serial.append(wall)
        print(f"  run {k + 1}: serial  {wall:6.1f} s (cells {min(cells):.2f}-{max(cells):.2f} s)")
        wall, _ = timed(heavy, args.workers)
        cluster.append(wall)
        print(f"  run {k + 1}: cluster {wall:6.1f} s (start-up included)")
    s, c = statistics.median(serial), statistics.median(cluster)
    print(f"median: serial {s:.1f} s, cluster {c:.1f} s: the cluster is {s / c:.2f}x faster")
    t0 = time.perf_counter()
    timed(trivial, 0)
    serial_ms = 1000 * (time.perf_counter() - t0) / len(trivial.cells)
    over = statistics.median(cluster_overhead(trivial, args.workers)
                             for _ in range(args.repeats))
    print(f"per-task overhead on a running cluster: {over:.0f} ms a cell (median of "
          f"{args.repeats}); a trivial cell serial takes {serial_ms:.0f} ms in all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
