"""Initial swarms from a file: `fleet sim --initial FILE.npz` flies exactly these.

    positions  (S, N, 2) float, metres ENU (S swarms of N >= 3 robots)
    headings   (S, N) float, radians counter-clockwise from East
    field      optional: the [field] table as JSON text (np.savez(..., field=json.dumps({...})))
               for the swarms' field, in place of the mission's

So anyone can fly the same swarms through another implementation and compare swarm by swarm
(summary.json's "per_swarm").
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from fleet.errors import FleetError


def load_initial(path: str | Path) -> tuple[np.ndarray, np.ndarray, dict | None]:
    """(positions (S, N, 2), headings (S, N), the [field] table or None) of an initial-swarms
    file; FleetError naming the file and the array when it is not one."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except FileNotFoundError:
        raise FleetError(f"{path}: no such initial-swarms file") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise FleetError(f"{path}: not an .npz of arrays ({exc})") from None
    for name in ("positions", "headings"):
        if name not in arrays:
            raise FleetError(f"{path}: no array {name!r} (it has {sorted(arrays)})")
    pos, head = arrays["positions"], arrays["headings"]
    if pos.ndim != 3 or pos.shape[-1] != 2 or pos.shape[1] < 3 or pos.shape[0] < 1:
        raise FleetError(f"{path}: positions: expected shape (S, N, 2) with N >= 3, got "
                         f"{pos.shape}")
    if head.shape != pos.shape[:2]:
        raise FleetError(f"{path}: headings: expected shape {pos.shape[:2]}, got {head.shape}")
    for name, a in (("positions", pos), ("headings", head)):
        if not np.issubdtype(a.dtype, np.number) or not np.all(np.isfinite(a)):
            raise FleetError(f"{path}: {name}: expected finite numbers")
    field = None
    if "field" in arrays:
        try:
            field = json.loads(str(arrays["field"]))
        except ValueError as exc:
            raise FleetError(f"{path}: field: expected the [field] table as JSON ({exc})") \
                from None
        if not isinstance(field, dict):
            raise FleetError(f"{path}: field: expected a JSON object, got {field!r}")
    return pos.astype(float), head.astype(float), field


def per_swarm(stats, speed: float | None) -> dict:
    """The per-swarm results of one dynamics, JSON-ready (None: never reached): d0, time to
    each epsilon (s), whether it stayed, the ratio to the straight-line bound, final distance
    and orbit radius (m)."""

    def listed(a) -> list:
        return [None if not np.isfinite(v) else round(float(v), 6) for v in a]

    out = {"d0": listed(stats.d0), "time": {}, "stays": {}, "ratio": {},
           "final_distance": listed(stats.final_distance),
           "orbit_radius": listed(stats.orbit_radius)}
    ratio = stats.time_ratio(speed) if speed else None
    for k, e in enumerate(stats.epsilons):
        out["time"][f"{e:g}"] = listed(stats.first_time[:, k])
        out["stays"][f"{e:g}"] = [bool(v) for v in stats.stays[:, k]]
        if ratio is not None:
            out["ratio"][f"{e:g}"] = listed(ratio[:, k])
    return out
