"""Running one cell of a sweep, on whichever Dask worker takes it: the task's only code.

`run_cell` never raises. Its result is a plain dict (what the cache keeps and the tables are
made of): the cell's key, index and axis values, its status and its rows.

- status "done" (sim) or "converged" / "failed" (live: the mission's own verdict; a failed
  mission, `fleet run`'s exit 1, is a result like any other);
- status "crashed" with `error`, one line, when the cell could not run at all (a FleetError
  such as the fakes not answering, or any exception); the sweep goes on without it and does not
  cache it, so running the sweep again tries it again.

A sim cell gives one row per dynamics (the summary `fleet sim` prints) and one per swarm (times
to each epsilon, final distance, orbit radius); a live cell one row, the flight's summary.
"""

from __future__ import annotations

import contextlib
import io
import math
import time
from pathlib import Path

import numpy as np

from fleet.errors import FleetError
from fleet.study.plan import OUTAGES_KEY, Cell

BIND_TRIES = 3  # another worker may take a cell's ports between the check and the bind


def run_cell(cell: Cell, runs: str | None = None) -> dict:
    """Run `cell` (sim: fleet.simulate; live: fleet.fly, its run folder under `runs`)."""
    started = time.perf_counter()
    out = {"key": cell.key, "index": cell.index, "values": cell.values, "error": None}
    try:
        if cell.mode == "sim":
            out.update(_sim(cell))
        else:
            out.update(_live(cell, runs or "runs"))
    except FleetError as exc:
        out.update(status="crashed", error=str(exc).splitlines()[0])
    except Exception as exc:  # a crash is data: the sweep records it and goes on
        line = str(exc).splitlines()[0] if str(exc) else ""
        out.update(status="crashed", error=f"{type(exc).__name__}: {line}".rstrip(": "))
    out.setdefault("rows", [])
    out.setdefault("swarms", [])
    out["seconds"] = round(time.perf_counter() - started, 3)
    return out


def _mission(cell: Cell):
    from fleet.mission.check import parse_mission

    return parse_mission(cell.text, Path(cell.base) if cell.base else None)


def _sim(cell: Cell) -> dict:
    from fleet.api.studies import simulate
    from fleet.sim.outages import parse_outage

    mission = _mission(cell)
    outages = tuple(parse_outage(o, mission.sim.robots, OUTAGES_KEY) for o in cell.outages)
    result = simulate(mission, outages=outages)
    exp = result.experiment
    rows, swarms = [], []
    for dyn, summary in result.summaries.items():
        row = {"dynamics": dyn, "swarms": summary["swarms"], "robots": exp.robots,
               "sim_seconds": summary["seconds"]}
        for eps, s in summary["epsilon"].items():
            for name in ("reached", "stays", "settled", "time_median", "ratio_median",
                         "ratio_p90"):
                row[f"{name}@{eps}"] = s.get(name)
        for name in ("orbit_radius", "final_distance", "deformation"):
            row[f"{name}_median"] = summary[name]["median"]
        rows.append(row)
        swarms += _swarm_rows(dyn, result.results[dyn].stats, exp.speed)
    return {"status": "done", "rows": rows, "swarms": swarms}


def _swarm_rows(dyn: str, stats, speed: float) -> list[dict]:
    """One row per swarm: its start distance, times to (and staying in) each epsilon, ratio
    to the straight-line bound, orbit radius and final distance (s, m; None: never)."""
    ratio = stats.time_ratio(speed) if dyn != "free" else np.full(stats.first_time.shape, np.nan)

    def num(v) -> float | None:
        return float(v) if math.isfinite(v) else None

    rows = []
    for i in range(len(stats.d0)):
        row = {"dynamics": dyn, "swarm": i, "d0": float(stats.d0[i]),
               "orbit_radius": float(stats.orbit_radius[i]),
               "final_distance": float(stats.final_distance[i])}
        for k, e in enumerate(stats.epsilons):
            row[f"time@{e:g}"] = num(stats.first_time[i, k])
            row[f"stays@{e:g}"] = bool(stats.stays[i, k])
            row[f"ratio@{e:g}"] = num(ratio[i, k])
        rows.append(row)
    return rows


def _live(cell: Cell, runs: str) -> dict:
    from fakes.ports import free_base_port
    from fleet.api.flights import fly

    mission = _mission(cell)
    heard = io.StringIO()  # the station's event lines: kept off the sweep's own output
    for attempt in range(BIND_TRIES):
        try:
            with contextlib.redirect_stdout(heard):
                result = fly(mission, Path(runs), base_port=free_base_port(mission.swarm.count))
            break
        except FleetError as exc:
            if "cannot bind" not in str(exc) or attempt == BIND_TRIES - 1:
                raise
    s = result.summary
    bound = s.straight_line_bound
    row = {"converged": s.converged, "time_to_source": s.time_to_source,
           "straight_line_bound": bound,
           "ratio": s.time_to_source / bound if s.time_to_source and bound else None,
           "final_distance": s.final_distance if math.isfinite(s.final_distance) else None,
           "duration": s.duration, "vehicles": len(s.vehicles),
           "losses": sum(s.lost.values()), "rejected": s.rejected,
           "unconfirmed": len(s.unconfirmed), "reason": s.reason, "folder": str(result.folder)}
    return {"status": "converged" if s.converged else "failed", "rows": [row]}
