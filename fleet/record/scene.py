"""The static scene of a recording: the field heatmap under the map, the source and its epsilon
circle, the vehicles' colours, and each map entity's look, logged once.

Map coordinates: a Rerun 2D view draws y downwards, so every map point is logged as
(east, -north) (`FLIP`) to keep North up; `fleet.record.rrd` converts back to ENU.
"""

from __future__ import annotations

import math

import numpy as np
import rerun as rr

from fleet.record import blueprint as bp
from fleet.record.config import RecorderConfig
from fleet.record.heatmap import heatmap
from fleet.record.rows import ORIGINS, SCALARS, VECTORS, row

BAND_QUANTILES = (10.0, 50.0, 90.0)
_QUANTILES = np.array(BAND_QUANTILES) / 100.0
FLIP = np.array([1.0, -1.0])  # ENU (east, north) -> Rerun 2D (east, -north), and back

# Tableau-10: distinct on the dark viewer background; vehicle colour = PALETTE[(id - 1) % 10].
PALETTE = np.array(
    [
        (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
        (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
    ],
    dtype=np.uint8,
)  # fmt: skip


def vehicle_colors(ids: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 RGB colour of each system id, stable across recordings."""
    return PALETTE[(np.asarray(ids, dtype=int) - 1) % len(PALETTE)]


def arrow_length(extent: tuple[float, float, float, float] | None, vehicles: int = 0) -> float:
    """Metres a heading arrow is drawn: 6 % of the map's larger side, 20 m without a map; for a
    swarm of more than 12, shorter as 1 / sqrt(vehicles), so a thousand arrows do not hide the
    map (the swarm's area grows with its number, each aircraft's share of it shrinks)."""
    length = 20.0 if extent is None else 0.06 * max(extent[1] - extent[0], extent[3] - extent[2])
    return length * min(1.0, math.sqrt(12.0 / vehicles)) if vehicles > 12 else length


def log_static_map(s: rr.RecordingStream, config: RecorderConfig) -> None:
    """The heatmap of `config.field` over its map extent, the source and its epsilon circle."""
    extent, field, source, epsilon = config.map_extent, config.field, config.source, config.epsilon
    if field is not None and extent is not None:
        xmin, xmax, ymin, ymax = extent
        image = heatmap(field, extent)
        h, w = image.shape[:2]
        s.log(
            bp.FIELD,
            rr.Image(image, draw_order=-10.0),
            rr.Transform3D(
                translation=[xmin, -ymax, 0.0],
                scale=[(xmax - xmin) / w, (ymax - ymin) / h, 1.0],
            ),
            static=True,
        )
    if source is not None:
        src = np.asarray(source, dtype=float) * FLIP
        s.log(
            bp.SOURCE,
            rr.Points2D(
                [src], radii=rr.Radius.ui_points(6.0), colors=[(255, 60, 60)], labels=["source"]
            ),
            static=True,
        )
        if epsilon:
            a = np.linspace(0.0, 2 * np.pi, 97)
            circle = src + epsilon * np.stack([np.cos(a), np.sin(a)], axis=-1)
            s.log(
                bp.SOURCE_EPSILON,
                rr.LineStrips2D(
                    [circle], colors=[(255, 60, 60)], radii=rr.Radius.ui_points(1.0)
                ),
                static=True,
            )


def band(values) -> np.ndarray:
    """(3,) float64: p10, median and p90 of `values` (NaN ignored; all NaN when none is), as
    np.percentile's default (linear) method gives them, from one sort: np.percentile's own
    bookkeeping costs several times the sort of a thousand values."""
    v = np.asarray(values, dtype=float).ravel()
    v = np.sort(v[np.isfinite(v)])
    if not len(v):
        return np.full(3, np.nan)
    at = _QUANTILES * (len(v) - 1)
    lo = np.floor(at).astype(np.intp)
    t = at - lo
    a, b = v[lo], v[np.minimum(lo + 1, len(v) - 1)]
    diff = b - a
    return np.where(t >= 0.5, b - diff * (1 - t), a + diff * t)  # numpy's own lerp


def spread(positions, centroid) -> float:
    """D = max |r_i - r_c| metres (NaN for no vehicle): the radius the map draws around the
    centroid, the paper's D."""
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    if not len(p):
        return math.nan
    x = p - np.asarray(centroid, dtype=float)
    return float(np.sqrt(np.max(np.einsum("ni,ni->n", x, x))))


def alive_per_network(ids, alive, networks) -> np.ndarray:
    """(K,) how many of the vehicles `ids` are alive on each of `networks` ((name, id offset,
    aircraft); fleet ids offset + 1 .. offset + aircraft)."""
    ids, alive = np.asarray(ids, dtype=int), np.asarray(alive, dtype=bool)
    return np.array([float(np.sum(alive & (ids > off) & (ids <= off + n)))
                     for _, off, n in networks])


def log_styles(s: rr.RecordingStream, networks=(), consensus: bool = False) -> None:
    """Per-entity looks, logged once as static so each frame carries only data; `networks`
    ((name, offset, aircraft)) names the per-network alive counts and, when given, the band
    series and the swarm's track and spread are styled too; with `consensus`, the comms graph
    and each vehicle's own m_d^i (fleet.record.onboard)."""
    ui = rr.Radius.ui_points
    if consensus:
        s.log(bp.COMMS_GRAPH, rr.LineStrips2D.from_fields(radii=ui(0.5),
                                                          colors=[(110, 110, 110)]), static=True)
        s.log(bp.OWN_M_D, rr.Arrows2D.from_fields(radii=ui(1.0), show_labels=False),
              static=True)
    if networks:
        s.log(bp.ALIVE_BY_NETWORK, rr.SeriesLines(names=[n for n, _, _ in networks]),
              static=True)
        for entity in (bp.DELTA_BAND, bp.OMEGA_BAND):
            s.log(entity, rr.SeriesLines(names=["p10", "median", "p90"],
                                         colors=[(120, 120, 200), (255, 255, 255),
                                                 (120, 120, 200)]), static=True)
        s.log(bp.CENTROID_TRACK, rr.Points2D.from_fields(radii=ui(1.5),
                                                         colors=[(255, 255, 255)]), static=True)
        s.log(bp.SPREAD, rr.Ellipses2D.from_fields(colors=[(255, 255, 255)], line_radii=ui(1.0)),
              static=True)
    s.log(bp.PREDICTION, rr.SeriesLines(names=["median", "p90"],
                                        colors=[(255, 255, 255), (120, 120, 200)]), static=True)
    s.log(bp.VEHICLES, rr.Points2D.from_fields(radii=ui(5.0)), static=True)
    s.log(bp.TRAILS, rr.Points2D.from_fields(radii=ui(1.0), show_labels=False), static=True)
    s.log(bp.HEADINGS, rr.Arrows2D.from_fields(radii=ui(1.5), show_labels=False), static=True)
    s.log(
        bp.CENTROID,
        rr.Points2D.from_fields(radii=ui(4.0), colors=[(255, 255, 255)], labels=["centroid"]),
        static=True,
    )
    s.log(bp.M_D, rr.Arrows2D.from_fields(radii=ui(2.0)), static=True)
    s.log(bp.WIND, rr.Arrows2D.from_fields(radii=ui(2.0), colors=[(90, 170, 255)],
                                           labels=["wind (10 s of it)"]), static=True)
    s.log(bp.WIND_SPEED, rr.SeriesLines(names=["speed", "spread"],
                                        colors=[(90, 170, 255), (120, 120, 200)]), static=True)


WIND_SECONDS = 10.0  # the map's wind arrow: where the air moves in this many seconds


def log_wind(emit, at: tuple[float, float], frame, centroid) -> None:
    """The swarm's wind estimate of `frame` (a ControlFrame), if it has one, with `emit` (the
    recorder's) at times `at`: an arrow from the map's `centroid` (1, 2) (flipped), and its
    speed and spread."""
    if frame.wind is None or not np.all(np.isfinite(frame.wind)):
        return
    vector = (WIND_SECONDS * np.asarray(frame.wind, dtype=float) * FLIP).reshape(1, 2)
    emit(at, bp.WIND, (ORIGINS, VECTORS), centroid, vector.astype(np.float32))
    emit(at, bp.WIND_SPEED, (SCALARS,), row(SCALARS, [float(np.hypot(*frame.wind)),
                                                      frame.wind_spread]))


def log_commanded_names(s: rr.RecordingStream, label: str, slot_ids) -> None:
    """Name and colour the per-vehicle lines of series/commanded/<label> (static)."""
    names = [f"v{i} {label}" for i in slot_ids]
    colors = vehicle_colors(np.array(slot_ids))
    s.log(f"{bp.COMMANDED}/{label}", rr.SeriesLines(names=names, colors=colors), static=True)
