"""Running a sweep on Dask `distributed`: the cells not cached yet, a progress line, the tables.

By default a local cluster on 127.0.0.1 with one single-threaded worker process per core (a
sim cell is numpy-bound and a live one runs its own fakes, so one cell per process at a time);
`scheduler` names an existing cluster instead (`tcp://HOST:PORT`), whose workers need only the
fleet package: a task carries its mission as text. `workers=0` runs the cells one after
another in this process, without Dask (the benchmark's baseline, and for debugging).

Each finished cell is cached as it arrives (fleet.study.results), so on Ctrl-C nothing
finished is lost: the tables are written from what is done and running the same sweep again
computes only the rest. A cell that crashes is recorded with its error line; a worker that
dies under a cell (Dask gives up on the task) is recorded the same way.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from fleet.errors import FleetError
from fleet.study import results as res
from fleet.study.cells import run_cell
from fleet.study.plan import Cell, Sweep, load_sweep


@dataclass(frozen=True)
class SweepResult:
    """A finished (or interrupted) sweep: its folder, key -> cell result (see
    fleet.study.cells), the summary table and the files written."""

    folder: Path
    sweep: Sweep
    results: dict
    table: str
    files: tuple[Path, ...]
    computed: int  # cells run this time (the rest came from the cache)

    @property
    def rows(self) -> list[dict]:
        """One row per cell (and dynamics in sim mode), as in cells.parquet."""
        return res.cell_rows(self.sweep, self.results)

    @property
    def swarms(self) -> list[dict]:
        """Sim mode: one row per cell and swarm, as in swarms.parquet."""
        return res.swarm_rows(self.sweep, self.results)


class Progress:
    """The progress line: cells done / failed / crashed, elapsed and ETA, on `stream` (one
    line per cell when it is no terminal)."""

    def __init__(self, total: int, cached: int, stream=None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.total, self.done, self.cached = total, cached, cached
        self.failed = self.crashed = 0
        self.started = time.monotonic()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def update(self, cell: Cell, result: dict) -> None:
        self.done += 1
        self.failed += result["status"] == "failed"
        self.crashed += result["status"] == "crashed"
        elapsed = time.monotonic() - self.started
        ran = self.done - self.cached
        eta = elapsed / ran * (self.total - self.done)
        bar = "#" * round(20 * self.done / self.total)
        line = (f"[{bar:<20}] {self.done}/{self.total} cells, {self.failed} failed, "
                f"{self.crashed} crashed, {elapsed:.0f} s, ETA {eta:.0f} s")
        if self.tty:
            end = "\n" if self.done == self.total else ""
            print(f"\r{line}", end=end, file=self.stream, flush=True)
        else:
            what = result["status"] + (f": {result['error']}" if result.get("error") else "")
            print(f"{line} | cell {cell.index + 1} ({cell.label}) {what}", file=self.stream,
                  flush=True)


def sweep(plan: Sweep | str | Path, out: str | Path | None = None, *,
          scheduler: str | None = None, workers: int | None = None,
          stream=None) -> SweepResult:
    """Run the sweep `plan` (a Sweep or a sweep file) into `out` (default `runs/sweep-<name>`),
    resuming from the cells cached there; progress and messages on `stream` (default
    stderr). KeyboardInterrupt after writing what finished."""
    plan = plan if isinstance(plan, Sweep) else load_sweep(plan)
    folder = Path(out) if out is not None else Path("runs") / f"sweep-{plan.name}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FleetError(f"{folder}: cannot create the sweep's folder ({exc.strerror})") from None
    stream = stream if stream is not None else sys.stderr
    results = res.cached(folder, plan.cells)
    todo = [c for c in plan.cells if c.key not in results]
    where = ("this process" if workers == 0 else scheduler or
             f"a local cluster of {workers or os.cpu_count() or 1} workers")
    print(f"sweep {plan.name} ({plan.mode}): {len(plan.cells)} cells, {len(results)} cached, "
          f"{len(todo)} to run on {where}", file=stream, flush=True)
    progress = Progress(len(plan.cells), len(results), stream)
    try:
        if workers == 0:
            for cell in todo:
                _arrived(folder, results, progress, cell, run_cell(cell, str(folder / "runs")))
        elif todo:
            _on_dask(plan, todo, folder, results, progress, scheduler, workers)
    except KeyboardInterrupt:
        _finish(plan, folder, results, len(results) - progress.cached)
        print(f"interrupted: {len(results)} of {len(plan.cells)} cells done, cached in "
              f"{res.cache_dir(folder)}; run the same sweep again to finish it", file=stream,
              flush=True)
        raise
    return _finish(plan, folder, results, len(todo))


def _arrived(folder: Path, results: dict, progress: Progress, cell: Cell, result: dict) -> None:
    res.keep(folder, result)
    results[cell.key] = result
    progress.update(cell, result)


def _on_dask(plan: Sweep, todo: list[Cell], folder: Path, results: dict, progress: Progress,
             scheduler: str | None, workers: int | None) -> None:
    from distributed import Client, LocalCluster, as_completed

    # the scheduler and its comms log in this process at INFO: only errors, unless -v asked
    root = logging.getLogger().level
    logging.getLogger("distributed").setLevel(root if root < logging.WARNING else logging.ERROR)
    cluster = None
    if scheduler is None:
        # a cell is one long numpy loop: the workers' stack sampler (every 10 ms) would only
        # take its time
        import dask

        dask.config.set({"distributed.worker.profile.enabled": False})
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, host="127.0.0.1", dashboard_address=None,
                               silence_logs=logging.ERROR)
    try:
        client = Client(scheduler or cluster, timeout="20s")
    except OSError as exc:
        if cluster is not None:
            cluster.close()
        raise FleetError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from None
    runs = str((folder / "runs").resolve())
    # longest first (Dask runs higher priorities first): the big cells do not end up alone
    # at the tail while the other workers idle
    costs = {cell.key: cost(cell) for cell in todo}  # each mission parsed once
    futures = {client.submit(run_cell, cell, runs, key=f"cell-{cell.key}",
                             priority=costs[cell.key]): cell
               for cell in sorted(todo, key=lambda c: costs[c.key], reverse=True)}
    try:
        for future in as_completed(futures):
            cell = futures[future]
            try:
                result = future.result()
            except Exception as exc:  # the worker died under it: a crash, recorded
                result = {"key": cell.key, "index": cell.index, "values": cell.values,
                          "status": "crashed", "rows": [], "swarms": [], "seconds": None,
                          "error": f"{type(exc).__name__}: {str(exc).splitlines()[0]}"}
            _arrived(folder, results, progress, cell, result)
    finally:
        client.cancel(list(futures))
        client.close()
        if cluster is not None:
            cluster.close()


def cost(cell: Cell) -> int:
    """A cell's expected work, to order the tasks by: sim, swarms x robots x steps x rows of
    dynamics; live, its seconds of vehicle time (whole seconds; only the order matters)."""
    from fleet.mission.check import parse_mission

    m = parse_mission(cell.text, None, read_key=False)
    if cell.mode == "live":
        return int(m.run.duration)
    rows = (2 if m.sim.dynamics == "both" else 1) + bool(cell.outages)
    return int(m.sim.swarms * m.sim.robots * m.run.duration / m.sim.dt * rows)


def _finish(plan: Sweep, folder: Path, results: dict, computed: int) -> SweepResult:
    """Write the tables, the summary table, the heat map and summary.json."""
    from fleet.study import heatmap

    files = []
    rows = res.cell_rows(plan, results)
    if rows:
        files.append(res.write_table(rows, folder / "cells", plan.format))
    swarms = res.swarm_rows(plan, results)
    if swarms:
        files.append(res.write_table(swarms, folder / "swarms", plan.format))
    text = res.table(plan, results)
    (folder / "table.txt").write_text(text + "\n")
    files.append(folder / "table.txt")
    if results and plan.heatmap:
        files.append(heatmap.draw(plan, results, folder / "heatmap.png"))
    statuses = [r["status"] for r in results.values()]
    summary = {"sweep": plan.name, "mode": plan.mode, "file": str(plan.path),
               "cells": len(plan.cells), "finished": len(results), "computed": computed,
               **{s: statuses.count(s) for s in ("done", "converged", "failed", "crashed")},
               "files": [p.name for p in files]}
    (folder / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    return SweepResult(folder, plan, results, text, tuple(files), computed)
