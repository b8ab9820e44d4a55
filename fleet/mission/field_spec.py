"""The `[field]` table of a mission file: which field model it names, and grid files.

`field_from_spec` checks the table, types before ranges (kinds, keys, then each value's type and
shape: a string or a boolean is no number), and builds the model of `fleet.core.fields`, whose
own checks then hold the ranges; a grid's values are read here from a `.npy` array or a `.csv`
of numbers, a regular file under its size cap (fleet.mission.files). Every fault is a
FieldError naming the key and the value.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from fleet.core.fields import (
    Field,
    FieldError,
    GaussianField,
    GaussianSumField,
    GridField,
    QuadraticField,
    as_pair,
)
from fleet.core.plume import STABILITIES, PlumeField
from fleet.mission.files import open_bounded, shown

GRID_SUFFIXES = (".npy", ".csv")


def read_grid(path: Path, extent, fill: float | None = None) -> GridField:
    """A grid field from a `.npy` array or a `.csv` of numbers (rows south to north) over
    `extent` (xmin, xmax, ymin, ymax) metres; FieldError naming the file when it cannot be read,
    is no regular file or is over its size cap."""
    path = Path(path)
    if path.suffix not in GRID_SUFFIXES:
        raise FieldError(f"{path}: grid files must be .npy or .csv, not '{path.suffix}'")
    with open_bounded(path, f"grid file ({path.suffix})", FieldError) as fh:
        try:
            if path.suffix == ".npy":
                values = np.load(fh, allow_pickle=False)
            else:
                rows = csv.reader(io.TextIOWrapper(fh, encoding="utf-8", newline=""))
                values = np.array([[float(x) for x in row] for row in rows if row])
        except Exception as exc:  # noqa: BLE001 - numpy raises many kinds on a damaged file
            raise FieldError(f"{path}: cannot read grid: {exc or type(exc).__name__}") from None
    if not isinstance(values, np.ndarray) or values.dtype.kind not in "biuf":
        kind = getattr(values, "dtype", type(values))
        raise FieldError(f"{path}: a grid must hold real numbers, got {kind}")
    return GridField(values=values, extent=tuple(extent), fill=fill, name=str(path))


def _real(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _number(spec: dict, name: str, key: str, default: float) -> float:
    value = spec.get(name, default)
    if not _real(value):
        raise FieldError(f"{key}{name}: expected a number, got {shown(value)}")
    return float(value)


def _centre(spec: dict, key: str) -> tuple[float, float]:
    value = spec.get("centre", (0.0, 0.0))
    if not isinstance(value, list | tuple) or len(value) != 2 or not all(map(_real, value)):
        raise FieldError(f"{key}centre: expected [east, north] in metres, got {shown(value)}")
    return as_pair(value, f"{key}centre")


def _matrix(spec: dict, name: str, key: str, default) -> tuple[tuple[float, float], ...]:
    value = spec.get(name, default)
    if not (isinstance(value, list | tuple) and len(value) == 2 and all(
            isinstance(r, list | tuple) and len(r) == 2 and all(map(_real, r)) for r in value)):
        raise FieldError(f"{key}{name}: expected a 2x2 matrix of numbers, got {shown(value)}")
    return tuple((float(r[0]), float(r[1])) for r in value)


_KEYS = {
    "gaussian": {"kind", "peak", "centre", "std", "covariance"},
    "quadratic": {"kind", "peak", "centre", "matrix"},
    "gaussian_sum": {"kind", "components"},
    "grid": {"kind", "path", "extent", "fill"},
    "plume": {"kind", "source", "wind", "rate", "height", "radius", "stability", "altitude"},
}


def _known(spec: dict, kind: str, key: str) -> None:
    unknown = sorted(set(spec) - _KEYS[kind])
    if unknown:
        raise FieldError(f"{key.rstrip()}: unknown key '{unknown[0]}' for a {kind} field "
                         f"(expected one of {', '.join(sorted(_KEYS[kind]))})")


def _gaussian(spec: Any, key: str) -> GaussianField:
    """`key` prefixes each key in errors: "m.toml: [field] " or "...components[0].". """
    if not isinstance(spec, dict):
        raise FieldError(f"{key.rstrip('. ')}: expected a table, got {shown(spec)}")
    _known(spec, "gaussian", key)
    peak = _number(spec, "peak", key, 1.0)
    centre = _centre(spec, key)
    if "covariance" in spec and "std" in spec:
        raise FieldError(f"{key}covariance: give either 'std' or 'covariance', not both")
    if "covariance" in spec:
        cov = _matrix(spec, "covariance", key, None)
        return GaussianField(peak=peak, centre=centre, covariance=cov)
    return GaussianField.isotropic(peak=peak, centre=centre, std=_number(spec, "std", key, 10.0))


def _pair(spec: dict, name: str, key: str, default) -> tuple[float, float]:
    value = spec.get(name, default)
    if not isinstance(value, list | tuple) or len(value) != 2 or not all(map(_real, value)):
        raise FieldError(f"{key}{name}: expected [east, north], got {shown(value)}")
    return as_pair(value, f"{key}{name}")


def _plume(spec: dict, key: str, defaults: dict) -> PlumeField:
    """A plume (fleet.core.plume): its wind and reading height default to the mission's
    ([vehicles] wind, the middle of the altitude layers)."""
    stability = spec.get("stability", "D")
    if stability not in STABILITIES:
        raise FieldError(f"{key}stability: expected a Pasquill class, one of "
                         f"{', '.join(STABILITIES)}, got {shown(stability)}")
    height = _number(spec, "height", key, defaults.get("altitude", 100.0))
    return PlumeField(
        source_at=_pair(spec, "source", key, (0.0, 0.0)),
        wind=_pair(spec, "wind", key, defaults.get("wind", (0.0, 0.0))),
        rate=_number(spec, "rate", key, 1000.0), height=height,
        radius=_number(spec, "radius", key, 20.0), stability=stability,
        altitude=_number(spec, "altitude", key, defaults.get("altitude", height)))


def _grid(spec: dict, base_dir: Path | None, key: str) -> GridField:
    if "path" not in spec or "extent" not in spec:
        raise FieldError(f"{key.rstrip()}: a grid field needs 'path' and 'extent'")
    name = spec["path"]
    if not isinstance(name, str) or not name or "\0" in name:
        raise FieldError(f"{key}path: expected a file name (.npy or .csv), got {shown(name)}")
    path = Path(name).expanduser()
    if base_dir is not None and not path.is_absolute():
        path = Path(base_dir) / path
    extent = spec["extent"]
    if not isinstance(extent, list | tuple) or len(extent) != 4 or not all(map(_real, extent)):
        raise FieldError(f"{key}extent: expected [xmin, xmax, ymin, ymax] in metres, got "
                         f"{shown(extent)}")
    fill = None if spec.get("fill") is None else _number(spec, "fill", key, 0.0)
    return read_grid(path, tuple(float(e) for e in extent), fill)


def field_from_spec(spec: dict, base_dir: Path | None = None, where: str = "[field]",
                    defaults: dict | None = None) -> Field:
    """Build a field from its mission-file table (`[field]`), e.g. {"kind": "gaussian", "std": 10}.

    Kinds: gaussian (peak, centre, std | covariance), quadratic (peak, centre, matrix),
    gaussian_sum (components: a list of gaussian tables), grid (path to .npy/.csv relative to
    `base_dir`, extent [xmin, xmax, ymin, ymax] metres, optional fill), plume (source, wind,
    rate, height, radius, stability, altitude: fleet.core.plume; `defaults` gives its "wind"
    and reading "altitude" where the table does not). `where` names the table in errors
    ("m.toml: [field]").
    """
    if not isinstance(spec, dict):
        raise FieldError(f"{where}: expected a table, got {shown(spec)}")
    key = f"{where} "
    kind = spec.get("kind", "gaussian")
    if not isinstance(kind, str) or kind not in _KEYS:
        raise FieldError(f"{key}kind: expected one of {', '.join(_KEYS)}, got {shown(kind)}")
    try:
        if kind == "gaussian":
            return _gaussian(spec, key)
        _known(spec, kind, key)
        if kind == "quadratic":
            return QuadraticField(peak=_number(spec, "peak", key, 1.0), centre=_centre(spec, key),
                                  matrix=_matrix(spec, "matrix", key, ((1.0, 0.0), (0.0, 1.0))))
        if kind == "gaussian_sum":
            comps = spec.get("components")
            if not isinstance(comps, list) or not comps:
                raise FieldError(f"{key}components: expected a non-empty list of gaussian "
                                 f"tables, got {shown(comps)}")
            return GaussianSumField(
                tuple(_gaussian(c, f"{key}components[{k}].") for k, c in enumerate(comps)))
        if kind == "plume":
            return _plume(spec, key, defaults or {})
        return _grid(spec, base_dir, key)
    except (TypeError, ValueError) as exc:
        raise FieldError(f"{where}: {exc}") from None
