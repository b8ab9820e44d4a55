"""Mission files: TOML read with `tomllib`, validated into the frozen dataclasses of
`fleet.mission.spec`.

Any unknown key, wrong type or out-of-range value raises MissionError naming the file, the key
and what was expected.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any

from fleet.errors import MissionError
from fleet.mission.fault_tables import TABLES, read_tables
from fleet.mission.spec import (
    ControlSpec,
    Mission,
    RunSpec,
    SensorSpec,
    SimSpec,
    SwarmSpec,
    VehiclesSpec,
)

_NUMBER = (int, float)

_CHOICES = {
    ("swarm", "layout"): ("random", "circle", "line", "explicit"),
    ("control", "profile"): ("ardupilot", "rate"),
    ("run", "end"): ("loiter", "rtl"),
    ("vehicles", "kind"): ("fake", "endpoints"),
    ("sensor", "source"): ("model", "vehicle"),
    ("sim", "dynamics"): ("free", "unicycle", "both"),
}

_POSITIVE = {
    ("swarm", "radius"), ("swarm", "count"), ("control", "k_gamma"), ("control", "speed"),
    ("control", "rate_hz"),
    ("control", "max_turn_rate"), ("run", "duration"), ("run", "epsilon"), ("vehicles", "speedup"),
    ("vehicles", "roll_limit_deg"), ("vehicles", "wait"), ("sim", "swarms"), ("sim", "robots"),
    ("sim", "dt"), ("sim", "centroid_std"),
}

_NON_NEGATIVE = {
    ("run", "hold"), ("vehicles", "roll_tau"), ("vehicles", "altitude_step"),
    ("sensor", "noise_std"), ("control", "degenerate_below"), ("swarm", "seed"),
    ("sensor", "seed"), ("sim", "seed"),
}

# Closed ranges beyond the sign: (low, high) and what the bound means.
_RANGES = {
    ("vehicles", "roll_limit_deg"): (1.0, 89.0, "a bank limit in degrees"),
    ("control", "rate_hz"): (0.5, 100.0, "control ticks per second of vehicle time"),
    ("vehicles", "altitude"): (10.0, 10000.0, "metres above home for the first layer"),
    ("vehicles", "speedup"): (0.01, 1000.0, "a simulation speed-up"),
}
MAX_VEHICLES = 254  # MAVLink system ids 1..255, 255 being the ground station


class _Checker:
    def __init__(self, where: str):
        self.where = where

    def fail(self, key: str, message: str) -> MissionError:
        return MissionError(f"{self.where}{key}: {message}")

    def convert(self, section: str, name: str, value: Any, default: Any) -> Any:
        key = f"[{section}] {name}"
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise self.fail(key, f"expected true or false, got {value!r}")
            return value
        if isinstance(default, int) and not isinstance(default, bool):
            if isinstance(value, bool) or not isinstance(value, int):
                raise self.fail(key, f"expected an integer, got {value!r}")
            return value
        if isinstance(default, float):
            if isinstance(value, bool) or not isinstance(value, _NUMBER):
                raise self.fail(key, f"expected a number, got {value!r}")
            if not math.isfinite(value) and (section, name) != ("control", "max_turn_rate"):
                raise self.fail(key, f"expected a finite number, got {value!r}")
            return float(value)
        if isinstance(default, str):
            if not isinstance(value, str):
                raise self.fail(key, f"expected a string, got {value!r}")
            choices = _CHOICES.get((section, name))
            if choices and value not in choices:
                raise self.fail(key, f"expected one of {', '.join(choices)}, got {value!r}")
            return value
        if isinstance(default, tuple):
            return self.sequence(section, name, value)
        raise self.fail(key, f"unsupported value {value!r}")

    def numbers(self, key: str, value: Any, length: int | None = None) -> tuple[float, ...]:
        if not isinstance(value, list) or not all(
            isinstance(v, _NUMBER) and not isinstance(v, bool) for v in value
        ):
            raise self.fail(key, f"expected a list of numbers, got {value!r}")
        if length is not None and len(value) != length:
            raise self.fail(key, f"expected {length} numbers, got {len(value)}")
        return tuple(float(v) for v in value)

    def sequence(self, section: str, name: str, value: Any) -> tuple:
        key = f"[{section}] {name}"
        pairs = {("swarm", "centre"), ("vehicles", "wind"), ("sim", "radius"),
                 ("sim", "k_gamma_compare")}
        if (section, name) in pairs:
            return self.numbers(key, value, 2)
        if (section, name) == ("vehicles", "home"):
            return self.numbers(key, value, 3)
        if (section, name) in {("swarm", "headings_deg"), ("sim", "epsilons")}:
            return self.numbers(key, value)
        if (section, name) == ("swarm", "positions"):
            if not isinstance(value, list):
                raise self.fail(key, f"expected a list of [east, north] pairs, got {value!r}")
            return tuple(self.numbers(f"{key}[{i}]", p, 2) for i, p in enumerate(value))
        if (section, name) == ("vehicles", "endpoints"):
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise self.fail(key, f"expected a list of connection strings, got {value!r}")
            return tuple(value)
        if section == "vehicles" and name in TABLES:
            return read_tables(self.fail, key, name, value)
        raise self.fail(key, f"unsupported list {value!r}")

    def section(self, cls, section: str, table: Any):
        if not isinstance(table, dict):
            raise self.fail(f"[{section}]", f"expected a table, got {table!r}")
        known = {f.name: f.default for f in fields(cls)}
        values = {}
        for name, value in table.items():
            if name not in known:
                raise self.fail(
                    f"[{section}] {name}",
                    f"unknown key (expected one of: {', '.join(sorted(known))})",
                )
            values[name] = self.convert(section, name, value, known[name])
            if (section, name) in _POSITIVE and not values[name] > 0:
                raise self.fail(f"[{section}] {name}", f"must be positive, got {value!r}")
            if (section, name) in _NON_NEGATIVE and values[name] < 0:
                raise self.fail(f"[{section}] {name}", f"must be >= 0, got {value!r}")
            if (section, name) in _RANGES:
                low, high, what = _RANGES[section, name]
                if not low <= values[name] <= high:
                    raise self.fail(f"[{section}] {name}",
                                    f"expected {what} in [{low:g}, {high:g}], got {value!r}")
        return cls(**values)


def parse_mission(text: str, path: Path | None = None) -> Mission:
    """Validate mission TOML `text` (from `path`, used in messages and to resolve grid files)."""
    where = f"{path}: " if path is not None else ""
    check = _Checker(where)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MissionError(f"{where}not valid TOML: {exc}") from None
    top = {"name", "description", "field", "swarm", "control", "run", "vehicles", "sensor", "sim"}
    for key in data:
        if key not in top:
            raise check.fail(key, f"unknown key (expected one of: {', '.join(sorted(top))})")
    if "field" not in data:
        raise check.fail("[field]", "missing: every mission needs a [field] table")
    name = data.get("name", path.stem if path is not None else "mission")
    if not isinstance(name, str) or not name or any(c in name for c in "/\\"):
        raise check.fail("name", f"expected a non-empty string without slashes, got {name!r}")
    if not isinstance(data.get("description", ""), str):
        raise check.fail("description", "expected a string")
    mission = Mission(
        name=name,
        path=path,
        field=dict(data["field"]) if isinstance(data["field"], dict) else data["field"],
        swarm=check.section(SwarmSpec, "swarm", data.get("swarm", {})),
        control=check.section(ControlSpec, "control", data.get("control", {})),
        run=check.section(RunSpec, "run", data.get("run", {})),
        vehicles=check.section(VehiclesSpec, "vehicles", data.get("vehicles", {})),
        sensor=check.section(SensorSpec, "sensor", data.get("sensor", {})),
        sim=check.section(SimSpec, "sim", data.get("sim", {})),
        text=text,
    )
    _cross_check(mission, check)
    _ = mission.field_model  # built once, here: a bad table fails at load
    return mission


def _cross_check(m: Mission, check: _Checker) -> None:
    s = m.swarm
    if s.layout == "explicit":
        if not s.positions:
            raise check.fail("[swarm] positions", "layout 'explicit' needs positions")
        if len(s.positions) != s.count:
            raise check.fail(
                "[swarm] positions", f"has {len(s.positions)} entries but count is {s.count}"
            )
    if s.headings_deg and len(s.headings_deg) != s.count:
        raise check.fail(
            "[swarm] headings_deg", f"has {len(s.headings_deg)} entries but count is {s.count}"
        )
    if m.vehicles.kind == "endpoints":
        if not m.vehicles.endpoints:
            raise check.fail("[vehicles] endpoints", "kind 'endpoints' needs at least one endpoint")
        if len(m.vehicles.endpoints) < 3:
            raise check.fail(
                "[vehicles] endpoints",
                f"the swarm needs at least 3 vehicles, got {len(m.vehicles.endpoints)}",
            )
    elif s.count < 3:
        raise check.fail("[swarm] count", f"the swarm needs at least 3 vehicles, got {s.count}")
    if s.count > MAX_VEHICLES:
        raise check.fail("[swarm] count", f"at most {MAX_VEHICLES} vehicles (MAVLink system ids "
                                          f"1..255, 255 is the station's), got {s.count}")
    for key in TABLES:
        for item in getattr(m.vehicles, key):
            if item.vehicle > s.count:
                raise check.fail(f"[vehicles] {key}",
                                 f"vehicle {item.vehicle} does not exist (count is {s.count})")
    lat, lon, _ = m.vehicles.home
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise check.fail("[vehicles] home", f"expected [lat, lon, alt] with lat in [-90, 90] "
                                            f"and lon in [-180, 180], got {list(m.vehicles.home)}")
    lo, hi = m.sim.radius
    if not 0 < lo <= hi:
        raise check.fail("[sim] radius", f"expected 0 < min <= max, got {[lo, hi]}")
    if any(e <= 0 for e in m.sim.epsilons):
        raise check.fail("[sim] epsilons", f"must all be positive, got {list(m.sim.epsilons)}")
    if m.sim.robots < 3:
        raise check.fail("[sim] robots", f"the swarm needs at least 3 robots, got {m.sim.robots}")
    check_base_port(m.vehicles.base_port, s.count, check.fail)


def check_base_port(port: int, count: int, fail) -> None:
    """Vehicle i of `count` listens on port + 10 i: all of them must be valid unprivileged
    ports. `fail(key, message)` builds the error."""
    top = 65535 - 10 * max(count - 1, 0)
    if not 1024 <= port <= top:
        raise fail("[vehicles] base_port", f"expected 1024..{top} for {count} vehicles "
                                           f"(vehicle i on base_port + 10 i), got {port}")


def load_mission(path: str | Path) -> Mission:
    """Read and validate a mission file; MissionError (one line, naming the file) on any fault."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MissionError(f"{path}: no such mission file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MissionError(f"{path}: cannot read mission file: {exc}") from None
    return parse_mission(text, path)
