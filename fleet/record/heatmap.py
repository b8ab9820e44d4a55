"""The field as an image: the map view's heatmap, sampled on a regular grid (no Rerun here)."""

from __future__ import annotations

from typing import Protocol

import numpy as np

HEATMAP_PIXELS = 256

# Viridis at five stops, interpolated linearly for the field heatmap.
_VIRIDIS = np.array(
    [(68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37)], dtype=float
)


class ScalarField(Protocol):
    """What the heatmap needs of a `fleet.fields.Field`."""

    def value(self, points: np.ndarray) -> np.ndarray: ...


def heatmap(
    field: ScalarField, extent: tuple[float, float, float, float], pixels: int = HEATMAP_PIXELS
) -> np.ndarray:
    """(H, W, 3) uint8 image of the field over `extent`, row 0 = northern edge (North up).

    Args:
        field: anything with `value(points (..., 2) metres ENU) -> (...)`.
        extent: (xmin, xmax, ymin, ymax) metres ENU.
        pixels: samples along the longer side; square pixels.
    """
    xmin, xmax, ymin, ymax = extent
    step = max(xmax - xmin, ymax - ymin) / pixels
    xs = xmin + step * (np.arange(max(1, round((xmax - xmin) / step))) + 0.5)
    ys = ymax - step * (np.arange(max(1, round((ymax - ymin) / step))) + 0.5)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1)
    values = np.asarray(field.value(grid), dtype=float)
    finite = np.isfinite(values)
    lo, hi = (values[finite].min(), values[finite].max()) if finite.any() else (0.0, 1.0)
    t = np.where(finite, (values - lo) / (hi - lo if hi > lo else 1.0), 0.0)
    stops = np.linspace(0.0, 1.0, len(_VIRIDIS))
    rgb = np.stack([np.interp(t, stops, _VIRIDIS[:, c]) for c in range(3)], axis=-1)
    return rgb.astype(np.uint8)
