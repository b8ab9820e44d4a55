"""A sweep's results: the cache of finished cells, the row tables and the summary.

Files in the sweep's folder:

    cache/<key>.json     one finished cell (`fleet.study.cells.run_cell`'s dict), written when
                         it arrives (atomically: a rename), so an interrupted sweep keeps all
                         it finished; a cell's key hashes its mission text, outages and the
                         fleet version, so running the sweep again recomputes only the rest
    cells.parquet|csv    one row per cell (per cell and dynamics in sim mode): the axis values,
                         status, error line and the cell's figures
    swarms.parquet|csv   sim mode: one row per cell and swarm
    table.txt            the summary table the command prints
    heatmap.png          success rate and median time ratio over the two heat-map axes

The summary pools the seeds (and, in the heat map, every axis but its two): a sim cell's
success is the fraction of its swarms that came within epsilon (of the drop-out row when the
cell has outages, else the unicycles), its time ratio their median; a live cell succeeds when
the mission converged, its ratio is the time to the source over the straight-line bound.
"""

from __future__ import annotations

import csv
import json
import math
import os
import statistics
from pathlib import Path
from typing import Any

from fleet.errors import FleetError
from fleet.mission.files import parse_json, read_text
from fleet.study.plan import Cell, Sweep


def cache_dir(out: Path) -> Path:
    return out / "cache"


def cached(out: Path, cells: tuple[Cell, ...]) -> dict[str, dict]:
    """key -> result of the cells of `cells` already finished in `out`; a cached file that is
    no regular file, too large or not one cell's result is computed again."""
    found = {}
    for cell in cells:
        path = cache_dir(out) / f"{cell.key}.json"
        if not (path.exists() or path.is_symlink()):
            continue
        try:
            result = parse_json(read_text(path, "cached cell"), f"{path}: ")
        except FleetError:
            continue
        if isinstance(result, dict) and result.get("key") == cell.key:
            found[cell.key] = result
    return found


def keep(out: Path, result: dict) -> None:
    """Cache one finished cell (never a crashed one: it is tried again next time)."""
    if result.get("status") == "crashed":
        return
    folder = cache_dir(out)
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f".{result['key']}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(result) + "\n")
    tmp.replace(folder / f"{result['key']}.json")


def scalar(v: Any) -> Any:
    return v if v is None or isinstance(v, bool | int | float | str) else json.dumps(v)


def _axis_values(sweep: Sweep, cell: Cell) -> dict:
    """The cell's value of every axis, as a table column holds it."""
    return {name: scalar(cell.values.get(name)) for name in sweep.axes}


def _head(sweep: Sweep, cell: Cell, result: dict) -> dict:
    row = _axis_values(sweep, cell)
    row.update(cell=cell.index + 1, key=cell.key, status=result["status"],
               error=result.get("error"), seconds=result.get("seconds"))
    return row


def cell_rows(sweep: Sweep, results: dict[str, dict]) -> list[dict]:
    """One row per cell (and dynamics), in the cells' order; crashed cells included."""
    rows = []
    for cell in sweep.cells:
        result = results.get(cell.key)
        if result is None:
            continue
        head = _head(sweep, cell, result)
        rows += [head | row for row in result["rows"]] or [head]
    return rows


def swarm_rows(sweep: Sweep, results: dict[str, dict]) -> list[dict]:
    rows = []
    for cell in sweep.cells:
        result = results.get(cell.key)
        if result is not None:
            head = _axis_values(sweep, cell) | {"cell": cell.index + 1}
            rows += [head | row for row in result["swarms"]]
    return rows


def write_table(rows: list[dict], path: Path, fmt: str) -> Path:
    """Write `rows` as `path` with the suffix of `fmt` ("parquet" or "csv")."""
    path = path.with_suffix("." + fmt)
    columns = list(dict.fromkeys(k for row in rows for k in row))
    if fmt == "csv":
        with path.open("w", newline="") as f:
            writer = csv.DictWriter(f, columns)
            writer.writeheader()
            writer.writerows(rows)
        return path
    import pyarrow as pa
    import pyarrow.parquet as pq

    data = {c: _column([row.get(c) for row in rows]) for c in columns}
    pq.write_table(pa.table(data), path)
    return path


def _column(values: list) -> list:
    """One column of one type: numbers all floats when any is, else everything as text."""
    kinds = {type(v) for v in values if v is not None}
    if kinds <= {bool} or kinds <= {int} or kinds <= {str} or not kinds:
        return values
    if kinds <= {int, float}:
        return [None if v is None else float(v) for v in values]
    return [None if v is None else str(v) for v in values]


def primary(result: dict) -> dict | None:
    """The row a sim cell is judged by: the drop-out row when it has one, else the unicycles,
    else the first."""
    from fleet.sim.experiment import OUTAGE_ROW

    rows = {row.get("dynamics"): row for row in result["rows"]}
    for dyn in (OUTAGE_ROW, "unicycle"):
        if dyn in rows:
            return rows[dyn]
    return result["rows"][0] if result["rows"] else None


def outcome(sweep: Sweep, result: dict) -> tuple[float | None, float | None]:
    """(success in [0, 1], time ratio) of one cell; (None, None) when it crashed."""
    if result["status"] == "crashed":
        return None, None
    if sweep.mode == "live":
        return float(result["rows"][0]["converged"]), result["rows"][0]["ratio"]
    row = primary(result)
    eps = f"{sweep.epsilon if sweep.epsilon is not None else sweep.base.sim.epsilons[0]:g}"
    return row[f"reached@{eps}"], row[f"ratio_median@{eps}"]


def pooled(sweep: Sweep, results: dict[str, dict], by: tuple[str, ...]) -> dict[tuple, dict]:
    """Axis values of `by` -> {"cells", "crashed", "success" (mean), "ratio" (median)}."""
    groups: dict[tuple, dict] = {}
    for cell in sweep.cells:
        result = results.get(cell.key)
        if result is None:
            continue
        group = groups.setdefault(tuple(scalar(cell.values[a]) for a in by),
                                  {"cells": 0, "crashed": 0, "success": [], "ratio": []})
        group["cells"] += 1
        success, ratio = outcome(sweep, result)
        if success is None:
            group["crashed"] += 1
            continue
        group["success"].append(success)
        if ratio is not None and math.isfinite(ratio):
            group["ratio"].append(ratio)
    for group in groups.values():
        group["success"] = statistics.fmean(group["success"]) if group["success"] else None
        group["ratio"] = statistics.median(group["ratio"]) if group["ratio"] else None
    return groups


def table(sweep: Sweep, results: dict[str, dict]) -> str:
    """The summary: one line per combination of the axes, the seeds pooled."""
    by = tuple(a for a in sweep.axes if a != "seed")
    what = ("converged" if sweep.mode == "live" else
            f"reached {sweep.epsilon or sweep.base.sim.epsilons[0]:g} m")
    head = [*by, "cells", what, "median time ratio", "crashed"]
    lines = []
    for values, g in pooled(sweep, results, by).items():
        success = "-" if g["success"] is None else f"{g['success']:.1%}"
        ratio = "-" if g["ratio"] is None else f"{g['ratio']:.3f}"
        lines.append([*(str(v) for v in values), str(g["cells"]), success, ratio,
                      str(g["crashed"])])
    widths = [max(len(h), *(len(line[i]) for line in lines)) if lines else len(h)
              for i, h in enumerate(head)]
    out = ["  ".join(h.rjust(w) for h, w in zip(head, widths, strict=True)),
           "  ".join("-" * w for w in widths)]
    out += ["  ".join(v.rjust(w) for v, w in zip(line, widths, strict=True)) for line in lines]
    return "\n".join(out)
