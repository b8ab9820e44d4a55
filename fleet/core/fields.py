"""Scalar fields sigma(r) over the plane: value, gradient and a bound on the Hessian.

Every field takes points of shape (..., 2) in metres ENU and returns values of shape (...) and
gradients of shape (..., 2), so one call serves one robot, a swarm or a batch of swarms.
`hessian_bound` is sup ||H_sigma||_2, the paper's 2M in eq. (5); Prop. 2.3 bounds
|L_hat - L| by M*D = hessian_bound/2 * D.

No I/O here: mission files name fields through `fleet.mission.field_spec`, which also reads grid
files. `describe` and `from_description` turn a model into a JSON-ready dict and back (how the
station hands the field to the fake autopilot's vehicle-side sensor).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from fleet.core.field_base import FieldError, as_pair
from fleet.core.plume import PlumeField


class Field(Protocol):
    """The interface every field model offers."""

    hessian_bound: float
    source: np.ndarray | None
    extent: tuple[float, float, float, float] | None

    def value(self, points: np.ndarray) -> np.ndarray:
        """sigma at `points` (..., 2) metres; returns (...)."""
        ...

    def gradient(self, points: np.ndarray) -> np.ndarray:
        """grad sigma at `points` (..., 2) metres; returns (..., 2) per metre."""
        ...


def _positive_definite(value, what: str) -> np.ndarray:
    """`value` as a symmetric positive definite 2x2 array, else FieldError naming `what`."""
    a = np.asarray(value, dtype=float)
    if a.shape != (2, 2) or not np.all(np.isfinite(a)) or not np.allclose(a, a.T):
        raise FieldError(f"{what} must be a symmetric 2x2 matrix, got {a.tolist()}")
    if np.linalg.eigvalsh(a).min() <= 0:
        raise FieldError(f"{what} must be positive definite, got {a.tolist()}")
    return a


def _points(points) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.shape[-1:] != (2,):
        raise FieldError(f"points must have shape (..., 2), got {p.shape}")
    return p


class _Unbounded:
    """A field over the whole plane with its maximum at `centre`."""

    centre: tuple[float, float]
    extent = None

    @property
    def source(self) -> np.ndarray:
        return np.asarray(self.centre, dtype=float)


@dataclass(frozen=True)
class GaussianField(_Unbounded):
    """sigma(r) = peak * exp(-1/2 (r - c)^T S^-1 (r - c)), S the covariance (metres^2).

    The Hessian is sigma * (S^-1 d d^T S^-1 - S^-1); its norm is largest at the centre, where it
    is peak * lambda_max(S^-1) (away from it the factor is at most 2 e^-1.5 < 1).
    """

    peak: float = 1.0
    centre: tuple[float, float] = (0.0, 0.0)
    covariance: tuple[tuple[float, float], tuple[float, float]] = ((100.0, 0.0), (0.0, 100.0))
    _precision: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        cov = _positive_definite(self.covariance, "gaussian covariance")
        if not (math.isfinite(self.peak) and self.peak > 0):
            raise FieldError(f"gaussian peak must be a positive number, got {self.peak}")
        object.__setattr__(self, "_precision", np.linalg.inv(cov))

    @classmethod
    def isotropic(cls, peak: float = 1.0, centre=(0.0, 0.0), std: float = 10.0) -> GaussianField:
        """A round Gaussian of standard deviation `std` metres."""
        if not (math.isfinite(std) and std > 0):
            raise FieldError(f"gaussian std must be positive, got {std}")
        s2 = float(std) ** 2
        return cls(peak=float(peak), centre=as_pair(centre), covariance=((s2, 0.0), (0.0, s2)))

    @property
    def hessian_bound(self) -> float:
        return float(self.peak * np.linalg.eigvalsh(self._precision).max())

    def value(self, points) -> np.ndarray:
        d = _points(points) - self.source
        q = np.einsum("...i,ij,...j->...", d, self._precision, d)
        return self.peak * np.exp(-0.5 * q)

    def gradient(self, points) -> np.ndarray:
        d = _points(points) - self.source
        return -self.value(points)[..., None] * (d @ self._precision)


@dataclass(frozen=True)
class QuadraticField(_Unbounded):
    """sigma(r) = peak - (r - c)^T A (r - c), A symmetric positive definite (per metre^2).

    Its Hessian is -2A everywhere, so the bound is 2 lambda_max(A).
    """

    peak: float
    centre: tuple[float, float]
    matrix: tuple[tuple[float, float], tuple[float, float]]

    def __post_init__(self) -> None:
        _positive_definite(self.matrix, "quadratic matrix (a maximum needs it)")
        if not math.isfinite(self.peak):
            raise FieldError(f"quadratic peak must be a finite number, got {self.peak}")

    @property
    def hessian_bound(self) -> float:
        return float(2.0 * np.linalg.eigvalsh(np.asarray(self.matrix)).max())

    def value(self, points) -> np.ndarray:
        d = _points(points) - self.source
        return self.peak - np.einsum("...i,ij,...j->...", d, np.asarray(self.matrix), d)

    def gradient(self, points) -> np.ndarray:
        d = _points(points) - self.source
        return -2.0 * d @ np.asarray(self.matrix)


@dataclass(frozen=True)
class GaussianSumField:
    """A sum of Gaussians (several plumes). The source is the highest-valued component centre
    refined by gradient ascent; the Hessian bound is the sum of the components' bounds."""

    components: tuple[GaussianField, ...]

    def __post_init__(self) -> None:
        if not self.components:
            raise FieldError("gaussian_sum needs at least one component")

    @property
    def extent(self) -> None:
        return None

    @property
    def hessian_bound(self) -> float:
        return float(sum(c.hessian_bound for c in self.components))

    @property
    def source(self) -> np.ndarray:
        centres = np.array([c.source for c in self.components])
        r = centres[np.argmax(self.value(centres))].copy()
        step = 1.0 / self.hessian_bound
        for _ in range(2000):
            g = self.gradient(r)
            r = r + step * g
            if np.linalg.norm(g) * step < 1e-9:
                break
        return r

    def value(self, points) -> np.ndarray:
        p = _points(points)
        return sum(c.value(p) for c in self.components)

    def gradient(self, points) -> np.ndarray:
        p = _points(points)
        return sum(c.gradient(p) for c in self.components)


@dataclass(frozen=True)
class GridField:
    """A field sampled on a regular grid, bilinearly interpolated.

    `values` has shape (rows, cols): row 0 is the southern edge (y = ymin), column 0 the western
    edge (x = xmin); `extent` = (xmin, xmax, ymin, ymax) metres. Outside the extent a query raises
    FieldError unless `fill` is given, in which case it returns `fill` (gradient 0). The Hessian
    bound is estimated from the grid's second differences (bilinear interpolation itself is only
    piecewise smooth, so this is the bound of the sampled field, not of the interpolant).
    """

    values: np.ndarray
    extent: tuple[float, float, float, float]
    fill: float | None = None
    name: str = "grid"

    def __post_init__(self) -> None:
        v = np.asarray(self.values, dtype=float)
        if v.ndim != 2 or min(v.shape) < 2:
            raise FieldError(
                f"{self.name}: grid must be 2-D with at least 2x2 samples, got {v.shape}"
            )
        if not np.all(np.isfinite(v)):
            raise FieldError(f"{self.name}: grid contains NaN or infinite values")
        xmin, xmax, ymin, ymax = (float(e) for e in self.extent)
        if self.fill is not None and not math.isfinite(self.fill):
            raise FieldError(f"{self.name}: fill must be a finite number, got {self.fill}")
        if not (xmax > xmin and ymax > ymin):
            raise FieldError(f"{self.name}: extent must be [xmin, xmax, ymin, ymax] with max > min")
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "extent", (xmin, xmax, ymin, ymax))

    @property
    def spacing(self) -> tuple[float, float]:
        xmin, xmax, ymin, ymax = self.extent
        rows, cols = self.values.shape
        return (xmax - xmin) / (cols - 1), (ymax - ymin) / (rows - 1)

    @property
    def source(self) -> np.ndarray:
        row, col = np.unravel_index(np.argmax(self.values), self.values.shape)
        hx, hy = self.spacing
        return np.array([self.extent[0] + col * hx, self.extent[2] + row * hy])

    @property
    def hessian_bound(self) -> float:
        v = self.values
        hx, hy = self.spacing
        bounds = [0.0]
        if v.shape[1] >= 3:
            bounds.append(np.abs(np.diff(v, 2, axis=1)).max() / hx**2)
        if v.shape[0] >= 3:
            bounds.append(np.abs(np.diff(v, 2, axis=0)).max() / hy**2)
        bounds.append(np.abs(np.diff(np.diff(v, axis=0), axis=1)).max() / (hx * hy))
        return float(np.sqrt(2.0) * max(bounds))

    def contains(self, points) -> np.ndarray:
        """Whether `points` (..., 2) metres lie inside the extent; returns (...) bool."""
        p = _points(points)
        xmin, xmax, ymin, ymax = self.extent
        x, y = p[..., 0], p[..., 1]
        return (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)

    def _locate(self, points):
        p = _points(points)
        inside = self.contains(p)
        if self.fill is None and not np.all(inside):
            bad = p[~inside][0]
            raise FieldError(
                f"{self.name}: point ({bad[0]:.1f}, {bad[1]:.1f}) m is outside the grid extent "
                f"{list(self.extent)} and no fill value is declared"
            )
        hx, hy = self.spacing
        rows, cols = self.values.shape
        xmin, _, ymin, _ = self.extent
        fx = np.clip((p[..., 0] - xmin) / hx, 0.0, cols - 1)
        fy = np.clip((p[..., 1] - ymin) / hy, 0.0, rows - 1)
        i = np.minimum(fx.astype(int), cols - 2)
        j = np.minimum(fy.astype(int), rows - 2)
        return inside, fx - i, fy - j, i, j

    def value(self, points) -> np.ndarray:
        inside, tx, ty, i, j = self._locate(points)
        v = self.values
        out = (
            v[j, i] * (1 - tx) * (1 - ty)
            + v[j, i + 1] * tx * (1 - ty)
            + v[j + 1, i] * (1 - tx) * ty
            + v[j + 1, i + 1] * tx * ty
        )
        return np.where(inside, out, self.fill if self.fill is not None else 0.0)

    def gradient(self, points) -> np.ndarray:
        inside, tx, ty, i, j = self._locate(points)
        v = self.values
        hx, hy = self.spacing
        gx = ((v[j, i + 1] - v[j, i]) * (1 - ty) + (v[j + 1, i + 1] - v[j + 1, i]) * ty) / hx
        gy = ((v[j + 1, i] - v[j, i]) * (1 - tx) + (v[j + 1, i + 1] - v[j, i + 1]) * tx) / hy
        g = np.stack([gx, gy], axis=-1)
        return np.where(inside[..., None], g, 0.0)


def length_scale(field: Field) -> float:
    """The distance in metres over which the field changes by its own size: a Gaussian's
    smallest standard deviation (the smallest component's, for a sum); otherwise
    sqrt(range / H) with H the Hessian bound and range the peak (quadratic) or the spread of
    the grid's values; 1 m where that is 0. The noise-robust L_hat averages over the time the
    swarm needs to fly it (fleet.core.robust), and the search's legs are at least this long."""
    if isinstance(field, GaussianField):
        return float(np.sqrt(np.linalg.eigvalsh(np.asarray(field.covariance, float)).min()))
    if isinstance(field, GaussianSumField):
        return min(length_scale(c) for c in field.components)
    if hasattr(field, "radius"):  # a plume: its narrowest width, the source's
        return float(field.radius)
    if isinstance(field, QuadraticField):
        spread = abs(field.peak)
    elif isinstance(field, GridField):
        spread = float(np.ptp(field.values))
    else:
        spread = 0.0
    h = field.hessian_bound
    return float(np.sqrt(spread / h)) if spread > 0 and h > 0 else 1.0


def describe(field: Field) -> dict:
    """The model as a JSON-ready dict that `from_description` rebuilds exactly (grids carry
    their values)."""
    if isinstance(field, GaussianField):
        return {"model": "gaussian", "peak": field.peak, "centre": list(field.centre),
                "covariance": [list(r) for r in field.covariance]}
    if isinstance(field, QuadraticField):
        return {"model": "quadratic", "peak": field.peak, "centre": list(field.centre),
                "matrix": [list(r) for r in field.matrix]}
    if isinstance(field, GaussianSumField):
        return {"model": "gaussian_sum", "components": [describe(c) for c in field.components]}
    if isinstance(field, GridField):
        return {"model": "grid", "values": field.values.tolist(), "extent": list(field.extent),
                "fill": field.fill, "name": field.name}
    if hasattr(field, "describe"):  # a plume (fleet.core.plume) describes itself
        return field.describe()
    raise FieldError(f"cannot describe a {type(field).__name__}")


def from_description(d: dict) -> Field:
    """The model `describe` gave `d` for; FieldError on anything else."""
    try:
        model = d["model"]
        if model == "gaussian":
            return GaussianField(peak=float(d["peak"]), centre=as_pair(d["centre"]),
                                 covariance=tuple(tuple(map(float, r)) for r in d["covariance"]))
        if model == "quadratic":
            return QuadraticField(peak=float(d["peak"]), centre=as_pair(d["centre"]),
                                  matrix=tuple(tuple(map(float, r)) for r in d["matrix"]))
        if model == "gaussian_sum":
            return GaussianSumField(tuple(from_description(c) for c in d["components"]))
        if model == "grid":
            return GridField(values=np.asarray(d["values"], dtype=float), extent=d["extent"],
                             fill=d["fill"], name=d.get("name", "grid"))
        if model == "plume":
            return PlumeField.from_description(d)
    except (KeyError, TypeError, ValueError) as exc:
        raise FieldError(f"not a field description: {exc!r}") from None
    raise FieldError(f"unknown field model {d.get('model')!r}")
