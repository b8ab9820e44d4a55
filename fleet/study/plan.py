"""A sweep file: one base mission, axes over its keys and named variants, and the cells they span.

    [sweep]
    name = "gains"                  # default: the file's name without .toml
    mode = "sim"                    # "sim": many random swarms a cell (fleet.simulate);
                                    # "live": one mission a cell against the fakes (fleet.fly)
    mission = "paper-sim.toml"      # the base mission, relative to this file (sim: default the
                                    # paper's setup, a Gaussian of std 10)
    seeds = [0, 1]                  # one cell per seed: sim the swarms' [sim] seed, live the
                                    # [swarm] seed (default: the mission's own, one cell)
    swarms = 200                    # sim: random swarms a cell (default: the mission's)
    format = "parquet"              # the result tables: "parquet" (default) or "csv"
    heatmap = ["control.k_gamma", "sim.robots"]  # the figure's two axes (default: the first
                                    # two; a sweep of one axis draws none)
    epsilon = 1.0                   # the neighbourhood (m) the table and figures report (sim;
                                    # default the mission's first)

    [fixed]                         # dotted mission keys set in every cell
    "sim.dynamics" = "unicycle"

    [axes]                          # a dotted mission key -> the values to try
    "control.k_gamma" = [0.2, 0.5, 1.0, 2.0]
    "sim.robots" = [3, 5, 10, 20]

    [variants.link]                 # a named axis: each entry a set of mission changes
    clean = {}
    "loss 20 %" = { "vehicles.impairments" = [{ loss = 0.2 }] }

Cells are the product of the axes, then the variants, then the seeds, in the file's order. In
sim mode `swarm.count` also sets `sim.robots` (the swarm's size offline) and the key
`sim.outages` (a list of "ROBOT:START[:END]", as `fleet sim --outage`) adds drop-outs and late
joiners. Every cell is built and validated here, before anything runs: a bad key or value is a
one-line FleetError naming the sweep file, the cell and the key.

A cell carries its mission as TOML text (with its seed and swarm count in it), so a worker on
another machine needs only the package; its key is the hash of everything it runs with.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fleet.errors import FleetError
from fleet.mission.check import load_mission
from fleet.mission.files import parse_toml, read_text, safe_name, shown
from fleet.mission.spec import Mission
from fleet.sim.outages import parse_outage

MODES = ("sim", "live")
FORMATS = ("parquet", "csv")
OUTAGES_KEY = "sim.outages"  # not a mission key: the sim's drop-outs, ROBOT:START[:END] each
PAPER_TEXT = '[field]\nkind = "gaussian"\nstd = 10.0\n'  # the default base of a sim sweep
MAX_CELLS = 10000  # a sweep of more is a typo in an axis, or a study for many machines' days
MINIMAL = '[axes] "control.k_gamma" = [0.5, 1.0]'


@dataclass(frozen=True)
class Cell:
    """One run of a sweep. values: axis -> its value here (a variant's name for a named axis),
    seed included; text: the cell's mission as TOML; base: the base mission's path (grid and
    key files resolve against its folder); outages: ROBOT:START[:END] texts (sim)."""

    index: int
    values: dict[str, Any]
    text: str
    base: str | None
    outages: tuple[str, ...] = ()
    mode: str = "sim"

    @property
    def key(self) -> str:
        """The hash of everything the cell runs with: equal keys give equal results."""
        from fleet import __version__

        blob = json.dumps({"mode": self.mode, "text": self.text, "outages": self.outages,
                           "version": __version__}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    @property
    def label(self) -> str:
        return ", ".join(f"{k} = {v}" for k, v in self.values.items())


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file: its cells and how to report them."""

    name: str
    path: Path
    mode: str
    axes: tuple[str, ...]  # every axis in order, the named variants' and "seed" included
    cells: tuple[Cell, ...]
    format: str = "parquet"
    heatmap: tuple[str, ...] = ()
    epsilon: float | None = None
    base: Mission | None = field(default=None, repr=False)


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file and every cell it spans; FleetError (one line, naming
    the file) on any fault."""
    path = Path(path)
    data = parse_toml(read_text(path, "sweep file"), f"{path}: ")
    try:
        return parse_sweep(data, path)
    except RecursionError:
        raise FleetError(f"{path}: tables nested too deeply") from None


def parse_sweep(data: dict, path: Path) -> Sweep:
    """The Sweep of the parsed TOML `data` of the file `path`: the file's own keys checked,
    types first, then every cell built and validated."""

    def fail(key: str, why: str) -> FleetError:
        return FleetError(f"{path}: {key}: {why}")

    unknown = set(data) - {"sweep", "fixed", "axes", "variants"}
    if unknown:
        raise fail(sorted(unknown)[0], "unknown table (expected [sweep], [fixed], [axes], "
                                       "[variants])")
    head = _table(data, "sweep", fail)
    known = {"name", "mode", "mission", "seeds", "swarms", "format", "heatmap", "epsilon"}
    for key in head:
        if key not in known:
            raise fail(f"[sweep] {key}", f"unknown key (expected one of {sorted(known)})")
    mode = _choice(head, "mode", MODES, fail)
    fmt = _choice(head, "format", FORMATS, fail)
    name = head.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise fail("[sweep] name", f"expected a string, got {shown(name)}")
    heat, eps = _heatmap(head, fail), _epsilon(head, fail)
    seeds = head.get("seeds")
    if seeds is not None and (not isinstance(seeds, list) or not seeds
                              or not all(type(s) is int and 0 <= s < 2**32 for s in seeds)):
        raise fail("[sweep] seeds", f"expected a list of seeds in [0, 4294967295], got "
                                    f"{shown(seeds)}")
    swarms = head.get("swarms")
    if swarms is not None and (type(swarms) is not int or swarms < 1 or mode != "sim"):
        raise fail("[sweep] swarms", f"expected a whole number >= 1 (sim mode), got "
                                     f"{shown(swarms)}")
    base = _base(head, path, mode, fail)
    axes = _axes(_table(data, "axes", fail), fail)
    variants = _variants(_table(data, "variants", fail), fail)
    if not axes and not variants and not seeds:
        raise FleetError(f"{path}: nothing to sweep: no [axes], [variants] or [sweep] seeds; "
                         f"a minimal sweep file is: {MINIMAL}")
    count = math.prod(len(v) for v in [*axes.values(), *variants.values(), seeds or [0]])
    if count > MAX_CELLS:
        raise FleetError(f"{path}: {count} cells; a sweep may have at most {MAX_CELLS}")
    fixed = _flat(_table(data, "fixed", fail))
    cells = _cells(base, mode, fixed, axes, variants, seeds, swarms, path)
    names = tuple(axes) + tuple(variants) + (("seed",) if seeds else ())
    heat = heat if heat is not None else (names[:2] if len(names) >= 2 else ())
    if heat and (not set(heat) <= set(names) or heat[0] == heat[1]):
        raise fail("[sweep] heatmap", f"expected two different axes of {list(names)}, "
                                      f"got {list(heat)}")
    if eps is not None and (mode != "sim" or eps not in base.sim.epsilons):
        raise fail("[sweep] epsilon", f"expected one of the mission's [sim] epsilons "
                                      f"{list(base.sim.epsilons)} (sim mode), got {eps:g}")
    return Sweep(name=safe_name(name, "sweep"), path=path, mode=mode, axes=names,
                 cells=tuple(cells), format=fmt, heatmap=heat, epsilon=eps, base=base)


def _choice(head: dict, key: str, choices: tuple[str, ...], fail) -> str:
    value = head.get(key, choices[0])
    if not isinstance(value, str) or value not in choices:
        raise fail(f"[sweep] {key}", f"expected one of {', '.join(choices)}, got {shown(value)}")
    return value


def _heatmap(head: dict, fail) -> tuple[str, ...] | None:
    """The heat map's two axes as written (None: not given, the first two)."""
    value = head.get("heatmap")
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != 2 or not all(
            isinstance(v, str) for v in value):
        raise fail("[sweep] heatmap", f"expected a list of two axis names, got {shown(value)}")
    return tuple(value)


def _epsilon(head: dict, fail) -> float | None:
    value = head.get("epsilon")
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise fail("[sweep] epsilon", f"expected a number, got {shown(value)}")
    return float(value)


def _table(data: dict, name: str, fail) -> dict:
    value = data.get(name, {})
    if not isinstance(value, dict):
        raise fail(f"[{name}]", "expected a table")
    return value


def _base(head: dict, path: Path, mode: str, fail) -> Mission:
    from fleet.mission.check import parse_mission

    name = head.get("mission")
    if name is None:
        if mode == "live":
            raise fail("[sweep] mission", "a live sweep needs a base mission file")
        return parse_mission(PAPER_TEXT)
    if not isinstance(name, str) or not name or "\0" in name:
        raise fail("[sweep] mission", f"expected a file name, got {shown(name)}")
    mission = Path(name).expanduser()
    try:
        return load_mission(mission if mission.is_absolute() else path.parent / mission)
    except FleetError as exc:
        raise fail("[sweep] mission", str(exc)) from None


def _axes(table: dict, fail, prefix: str = "") -> dict[str, list]:
    """Dotted key -> its values; nested tables ([axes.control] k_gamma = [...]) flattened."""
    out: dict[str, list] = {}
    for key, value in table.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_axes(value, fail, dotted + "."))
        elif not isinstance(value, list) or not value:
            raise fail(f"[axes] {dotted}", f"expected a non-empty list of values, got {value!r}")
        else:
            out[dotted] = value
    return out


def _variants(table: dict, fail) -> dict[str, dict[str, dict]]:
    """Named axis -> variant name -> its dotted mission changes."""
    out = {}
    for axis, entries in table.items():
        if not isinstance(entries, dict) or not entries:
            raise fail(f"[variants.{axis}]", "expected a table of named variants")
        for name, changes in entries.items():
            if not isinstance(changes, dict):
                raise fail(f"[variants.{axis}] {name}", "expected a table of mission keys")
        out[axis] = {name: _flat(changes) for name, changes in entries.items()}
    return out


def _flat(table: dict, prefix: str = "") -> dict[str, Any]:
    """A variant's changes as dotted keys (nested tables flattened)."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _cells(base: Mission, mode: str, fixed: dict, axes: dict, variants: dict, seeds, swarms,
           path: Path) -> list[Cell]:
    axis_values = [[(name, v, {name: v}) for v in values] for name, values in axes.items()]
    variant_values = [[(axis, name, changes) for name, changes in entries.items()]
                      for axis, entries in variants.items()]
    seed_key = "sim.seed" if mode == "sim" else "swarm.seed"
    seed_values = [[("seed", s, {seed_key: s}) for s in seeds]] if seeds else []
    cells = []
    for index, combo in enumerate(itertools.product(*axis_values, *variant_values,
                                                    *seed_values)):
        values = {name: shown for name, shown, _ in combo}
        changes: dict[str, Any] = dict(fixed)
        for _, _, more in combo:
            changes.update(more)
        cells.append(_cell(base, mode, index, values, changes, swarms, path))
    return cells


def _cell(base: Mission, mode: str, index: int, values: dict, changes: dict, swarms,
          path: Path) -> Cell:
    where = f"{path}: cell {index + 1} ({', '.join(f'{k} = {v}' for k, v in values.items())})"
    outages = changes.pop(OUTAGES_KEY, [])
    if mode == "sim":
        if "swarm.count" in changes:
            changes.setdefault("sim.robots", changes["swarm.count"])
        if swarms is not None:
            changes["sim.swarms"] = swarms
    elif outages:
        raise FleetError(f"{where}: {OUTAGES_KEY} is for sim sweeps; a live one uses "
                         "vehicles.faults")
    if not isinstance(outages, list):
        raise FleetError(f"{where}: {OUTAGES_KEY}: expected a list of ROBOT:START[:END]")
    try:
        mission = base.replace(changes)
        for text in outages:
            parse_outage(text, mission.sim.robots, OUTAGES_KEY)
    except FleetError as exc:
        raise FleetError(f"{where}: {exc}") from None
    return Cell(index=index, values=values, text=mission.text,
                base=None if base.path is None else str(base.path),
                outages=tuple(str(o) for o in outages), mode=mode)
