"""Missions written back as TOML text: what `Mission.replace` re-reads, and what a run's
run.json keeps, so that a variant made in Python replays as it flew.

Only what a mission file holds: tables of strings, booleans, integers, floats (inf and nan as
TOML spells them), arrays and inline tables.
"""

from __future__ import annotations

import json
import math
from typing import Any


def value(v: Any) -> str:
    """One TOML value."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a TOML basic string
    if isinstance(v, dict):
        return "{" + ", ".join(f"{key(k)} = {value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(value(x) for x in v) + "]"
    raise TypeError(f"no TOML form for {type(v).__name__} {v!r}")


def key(k: str) -> str:
    """A bare key when it may be one, else a quoted one."""
    return k if k and all(c.isalnum() or c in "-_" for c in k) else json.dumps(k)


def dumps(data: dict[str, Any]) -> str:
    """A whole document: the top-level keys, then one [table] per dict."""
    top = [f"{key(k)} = {value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    tables = [f"[{key(k)}]\n" + "".join(f"{key(kk)} = {value(vv)}\n" for kk, vv in v.items())
              for k, v in data.items() if isinstance(v, dict)]
    return "\n".join(top) + ("\n\n" if top else "") + "\n".join(tables)
