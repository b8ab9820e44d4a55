"""A run's folder and its manifest (run.json): what was flown, with what, and how it ended."""

from __future__ import annotations

import contextlib
import json
import math
import platform
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

import numpy as np

from fleet import __version__
from fleet.errors import FleetError

MANIFEST = "run.json"


def run_folder(out: Path, name: str) -> Path:
    """A new folder out/<name>-<UTC timestamp>[-k]; created with its parents."""
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    out = Path(out)
    for k in range(1000):
        path = out / (f"{name}-{stamp}" + (f"-{k}" if k else ""))
        try:
            path.mkdir(parents=True)
            return path
        except FileExistsError:
            continue
        except OSError as exc:
            raise FleetError(f"cannot create the run folder in {out}: {exc.strerror}") from None
    raise FleetError(f"cannot create a new run folder in {out}")


def versions() -> dict[str, str]:
    """The versions of fleet, Python and the packages a run depends on."""
    out = {"fleet": __version__, "python": platform.python_version()}
    for pkg in ("pymavlink", "rerun-sdk", "numpy", "scipy"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            out[pkg] = metadata.version(pkg)
    return out


def now_iso() -> str:
    """The UTC time now, ISO 8601."""
    return datetime.now(UTC).isoformat()


def write_manifest(path: Path, manifest: dict) -> None:
    """Write `manifest` as JSON (non-finite floats as null) atomically to `path`."""
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(_clean(manifest), indent=2, default=_json_default) + "\n")
    tmp.replace(path)


def _json_default(value):
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _clean(value):
    """Replace non-finite floats (inf/nan are not JSON) by None, recursively."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value
