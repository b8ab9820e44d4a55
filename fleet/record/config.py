"""What a recording shows besides the flight itself: the map's field, extent and source."""

from __future__ import annotations

from dataclasses import dataclass

from fleet.record.heatmap import ScalarField

BAND_FROM = 13  # vehicles: more lines than a plot can tell apart


@dataclass(frozen=True)
class RecorderConfig:
    """The static map of a recording and how long trails are.

    field: the field model drawn as the map heatmap, or None for no heatmap.
    extent: (xmin, xmax, ymin, ymax) metres ENU of the heatmap and the map's initial view; None
        uses `field.extent` when the field has one, else fits the data.
    source: (x, y) metres ENU of the known source, or None.
    epsilon: metres, radius of the arrival circle drawn around the source, or None.
    trail_seconds: seconds of vehicle time of past positions drawn as trails.
    vehicles: how many aircraft the mission flies; from BAND_FROM on, the default layout shows
        the per-vehicle series as bands (median and quantiles), each vehicle's own series in
        a tab beside them.
    networks: (name, id offset, aircraft) of each MAVLink network, for the alive count of each
        (fleet.link.network); empty: one network, no count.
    consensus: each vehicle flies its own m_d (fleet.core.onboard): the layout plots the
        largest angle of any m_d^i to the central m_d and the comms graph's parts.
    """

    field: ScalarField | None = None
    extent: tuple[float, float, float, float] | None = None
    source: tuple[float, float] | None = None
    epsilon: float | None = None
    trail_seconds: float = 30.0
    vehicles: int = 0
    networks: tuple[tuple[str, int, int], ...] = ()
    consensus: bool = False

    @property
    def banded(self) -> bool:
        """Whether per-vehicle series are shown as bands (a large swarm)."""
        return self.vehicles >= BAND_FROM

    @property
    def map_extent(self) -> tuple[float, float, float, float] | None:
        """The extent the map opens on: `extent`, else the field's own, else None."""
        extent = self.extent
        if extent is None and self.field is not None:
            extent = getattr(self.field, "extent", None)
        return None if extent is None else tuple(float(v) for v in extent)
