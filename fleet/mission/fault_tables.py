"""The fault-injection tables of a mission's [vehicles] section, for its fake aircraft.

`faults` (link silences), `rejects` (commands refused), `impairments` (lossy, slow or disordered
links), `reboots` (autopilot resets) and `power_on` (late joiners): each a list of tables, each
key checked for its type and range, every fault named by its key in the error.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, fields
from typing import Any

from fleet.link.commands import command_number
from fleet.link.protocol import PlaneMode
from fleet.mission.spec import FaultSpec, ImpairmentSpec, PowerOnSpec, RebootSpec, RejectSpec

# key -> (low, high, what): the ranges of the numbers in the tables (closed, inclusive)
_RANGES = {
    "vehicle": (1, 254, "a system id"),
    "silent_at": (0.0, 1e6, "seconds"), "back_at": (0.0, math.inf, "seconds"),
    "count": (1, 10**6, "a count"), "at": (0.0, 1e6, "seconds"), "down": (0.0, 600.0, "seconds"),
    "loss": (0.0, 0.95, "a probability"), "duplicate": (0.0, 0.95, "a probability"),
    "reorder": (0.0, 0.95, "a probability"), "latency": (0.0, 10.0, "seconds"),
    "jitter": (0.0, 10.0, "seconds"),
}
TABLES = {"faults": FaultSpec, "rejects": RejectSpec, "impairments": ImpairmentSpec,
          "reboots": RebootSpec, "power_on": PowerOnSpec}


def read_tables(fail, key: str, name: str, value: Any) -> tuple:
    """The list of tables `[vehicles] name` as its spec dataclasses; `fail(key, message)` makes
    the error (key is `key`, e.g. "[vehicles] faults", then "[i].field")."""
    cls = TABLES[name]
    columns = {f.name: f for f in fields(cls)}
    if not isinstance(value, list):
        raise fail(key, f"expected a list of tables {{{', '.join(columns)}}}")
    out = []
    for i, item in enumerate(value):
        k = f"{key}[{i}]"
        if not isinstance(item, dict):
            raise fail(k, f"expected a table, got {item!r}")
        unknown = set(item) - set(columns)
        if unknown:
            raise fail(k, f"unknown key '{sorted(unknown)[0]}'")
        values = {}
        for column in columns.values():
            if column.name not in item:
                if column.default is MISSING:
                    raise fail(f"{k}.{column.name}", "missing")
                continue
            values[column.name] = _value(fail, f"{k}.{column.name}", column, item[column.name])
        out.append(_checked(fail, k, cls(**values)))
    return tuple(out)


def _value(fail, key: str, column, raw: Any):
    default = column.default if column.default is not MISSING else None
    if isinstance(default, str) or column.type in ("str", str):
        if not isinstance(raw, str | int) or isinstance(raw, bool):
            raise fail(key, f"expected a name, got {raw!r}")
        return str(raw)
    integer = column.type in ("int", int)
    if isinstance(raw, bool) or not isinstance(raw, int if integer else (int, float)):
        raise fail(key, f"expected {'an integer' if integer else 'a number'}, got {raw!r}")
    low, high, what = _RANGES[column.name]
    if column.name == "vehicle" and column.default == 0:
        low, what = 0, "a system id (0: every vehicle)"
    if not (low <= raw <= high) or (raw != raw):
        raise fail(key, f"expected {what} in [{low:g}, {high:g}], got {raw!r}")
    return int(raw) if integer else float(raw)


def _checked(fail, k: str, spec):
    """The checks that span a table's keys."""
    if isinstance(spec, FaultSpec) and spec.back_at <= spec.silent_at:
        raise fail(f"{k}.back_at", f"must be after silent_at ({spec.silent_at:g}), got "
                                   f"{spec.back_at:g}")
    if isinstance(spec, RejectSpec):
        command = spec.command
        if not (command.isdigit() or command_number(command) is not None):
            raise fail(f"{k}.command", f"expected a MAV_CMD name or number, got {command!r}")
        return RejectSpec(spec.vehicle, command.upper(), spec.count)
    if isinstance(spec, ImpairmentSpec) and spec.direction not in ("down", "up", "both"):
        raise fail(f"{k}.direction", f"expected one of down, up, both, got {spec.direction!r}")
    modes = PlaneMode.__members__
    if isinstance(spec, RebootSpec) and spec.mode and spec.mode.upper() not in modes:
        raise fail(f"{k}.mode", f"expected a Plane mode ({', '.join(modes)}) or '', got "
                                f"{spec.mode!r}")
    return spec
