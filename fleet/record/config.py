"""What a recording shows besides the flight itself: the map's field, extent and source."""

from __future__ import annotations

from dataclasses import dataclass

from fleet.record.heatmap import ScalarField


@dataclass(frozen=True)
class RecorderConfig:
    """The static map of a recording and how long trails are.

    field: the field model drawn as the map heatmap, or None for no heatmap.
    extent: (xmin, xmax, ymin, ymax) metres ENU of the heatmap and the map's initial view; None
        uses `field.extent` when the field has one, else fits the data.
    source: (x, y) metres ENU of the known source, or None.
    epsilon: metres, radius of the arrival circle drawn around the source, or None.
    trail_seconds: seconds of vehicle time of past positions drawn as trails.
    """

    field: ScalarField | None = None
    extent: tuple[float, float, float, float] | None = None
    source: tuple[float, float] | None = None
    epsilon: float | None = None
    trail_seconds: float = 30.0

    @property
    def map_extent(self) -> tuple[float, float, float, float] | None:
        """The extent the map opens on: `extent`, else the field's own, else None."""
        extent = self.extent
        if extent is None and self.field is not None:
            extent = getattr(self.field, "extent", None)
        return None if extent is None else tuple(float(v) for v in extent)
