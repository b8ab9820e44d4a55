"""The `[field]` table of a mission file: which field model it names, and grid files.

`field_from_spec` checks the table (kinds, keys, shapes) and builds the model of
`fleet.core.fields`; a grid's values are read here from a `.npy` array or a `.csv` of numbers.
Every fault is a FieldError naming the key.
"""

from __future__ import annotations

import csv
from pathlib import Path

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


def read_grid(path: Path, extent, fill: float | None = None) -> GridField:
    """A grid field from a `.npy` array or a `.csv` of numbers (rows south to north) over
    `extent` (xmin, xmax, ymin, ymax) metres; FieldError naming the file when it cannot be read."""
    path = Path(path)
    try:
        if path.suffix == ".npy":
            values = np.load(path, allow_pickle=False)
        elif path.suffix == ".csv":
            with path.open(newline="") as fh:
                values = np.array([[float(x) for x in row] for row in csv.reader(fh) if row])
        else:
            raise FieldError(f"{path}: grid files must be .npy or .csv, not '{path.suffix}'")
    except FieldError:
        raise
    except Exception as exc:  # noqa: BLE001 - numpy raises many kinds on a damaged file
        raise FieldError(f"{path}: cannot read grid: {exc or type(exc).__name__}") from None
    if not isinstance(values, np.ndarray) or values.dtype.kind not in "biuf":
        kind = getattr(values, "dtype", type(values))
        raise FieldError(f"{path}: a grid must hold real numbers, got {kind}")
    return GridField(values=values, extent=tuple(extent), fill=fill, name=str(path))


def _matrix(value, what: str) -> tuple[tuple[float, float], tuple[float, float]]:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise FieldError(f"{what} must be a 2x2 matrix of numbers, got {value!r}") from None
    if a.shape != (2, 2):
        raise FieldError(f"{what} must be a 2x2 matrix, got shape {a.shape}")
    return (float(a[0, 0]), float(a[0, 1])), (float(a[1, 0]), float(a[1, 1]))


_KEYS = {
    "gaussian": {"kind", "peak", "centre", "std", "covariance"},
    "quadratic": {"kind", "peak", "centre", "matrix"},
    "gaussian_sum": {"kind", "components"},
    "grid": {"kind", "path", "extent", "fill"},
}


def _gaussian(spec: dict, where: str) -> GaussianField:
    unknown = set(spec) - _KEYS["gaussian"]
    if unknown:
        raise FieldError(f"{where}: unknown key '{sorted(unknown)[0]}' for a gaussian field")
    peak = float(spec.get("peak", 1.0))
    centre = as_pair(spec.get("centre", (0.0, 0.0)), f"{where}.centre")
    if "covariance" in spec and "std" in spec:
        raise FieldError(f"{where}: give either 'std' or 'covariance', not both")
    if "covariance" in spec:
        cov = _matrix(spec["covariance"], f"{where}.covariance")
        return GaussianField(peak=peak, centre=centre, covariance=cov)
    return GaussianField.isotropic(peak=peak, centre=centre, std=float(spec.get("std", 10.0)))


def field_from_spec(spec: dict, base_dir: Path | None = None, where: str = "field") -> Field:
    """Build a field from its mission-file table (`[field]`), e.g. {"kind": "gaussian", "std": 10}.

    Kinds: gaussian (peak, centre, std | covariance), quadratic (peak, centre, matrix),
    gaussian_sum (components: a list of gaussian tables), grid (path to .npy/.csv relative to
    `base_dir`, extent [xmin, xmax, ymin, ymax] metres, optional fill).
    """
    if not isinstance(spec, dict):
        raise FieldError(f"{where} must be a table, got {type(spec).__name__}")
    kind = spec.get("kind", "gaussian")
    if kind not in _KEYS:
        raise FieldError(f"{where}.kind must be one of {sorted(_KEYS)}, got {kind!r}")
    try:
        if kind == "gaussian":
            return _gaussian(spec, where)
        unknown = set(spec) - _KEYS[kind]
        if unknown:
            raise FieldError(f"{where}: unknown key '{sorted(unknown)[0]}' for a {kind} field")
        if kind == "quadratic":
            return QuadraticField(
                peak=float(spec.get("peak", 1.0)),
                centre=as_pair(spec.get("centre", (0.0, 0.0)), f"{where}.centre"),
                matrix=_matrix(spec.get("matrix", ((1.0, 0.0), (0.0, 1.0))), f"{where}.matrix"),
            )
        if kind == "gaussian_sum":
            comps = spec.get("components")
            if not isinstance(comps, list) or not comps:
                raise FieldError(f"{where}.components must be a non-empty list of gaussian tables")
            return GaussianSumField(
                tuple(_gaussian(c, f"{where}.components[{k}]") for k, c in enumerate(comps))
            )
        if "path" not in spec or "extent" not in spec:
            raise FieldError(f"{where}: a grid field needs 'path' and 'extent'")
        path = Path(spec["path"])
        if base_dir is not None and not path.is_absolute():
            path = Path(base_dir) / path
        extent = spec["extent"]
        if not isinstance(extent, list | tuple) or len(extent) != 4:
            raise FieldError(f"{where}.extent must be [xmin, xmax, ymin, ymax], got {extent!r}")
        fill = spec.get("fill")
        return read_grid(path, tuple(float(e) for e in extent),
                         None if fill is None else float(fill))
    except (TypeError, ValueError) as exc:
        raise FieldError(f"{where}: {exc}") from None
