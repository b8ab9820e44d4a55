"""The default Rerun layout of a fleet recording, and the entity paths it shows.

The map is a 2D view with North up: Rerun draws a 2D view's y axis downwards, so the recorder
logs every map point as (east, -north) and this view needs no transform of its own. Trails are
the vehicles' recent positions shown through a visible time range on one entity, not re-logged.
"""

from __future__ import annotations

import rerun.blueprint as rrb

MAP = "map"
FIELD = "map/field"
SOURCE = "map/source"
SOURCE_EPSILON = "map/source/epsilon"
VEHICLES = "map/vehicles"
TRAILS = "map/trails"
HEADINGS = "map/headings"
CENTROID = "map/centroid"
M_D = "map/m_d"
DISTANCE = "series/distance_to_source"
SIGMA_CENTROID = "series/sigma_centroid"
L_HAT_NORM = "series/l_hat_norm"
DEGENERACY = "series/degeneracy"
FEED_FORWARD = "series/feed_forward"  # A of omega = -k delta + A, rad/s
SEARCHING = "series/searching"  # 1 while the swarm flies the faint-plume search
DELTA = "series/delta"
OMEGA = "series/omega"
ALIVE = "series/links/alive"
COMMANDED = "series/commanded"
EVENTS = "events"

VEHICLE_TIME = "vehicle_time"
WALL_TIME = "wall_time"


def default_blueprint(
    extent: tuple[float, float, float, float] | None,
    *,
    trail_seconds: float = 30.0,
    with_commanded: bool = False,
) -> rrb.Blueprint:
    """Layout: the North-up map on the left, time series and the event log on the right.

    Args:
        extent: (xmin, xmax, ymin, ymax) metres ENU the map opens on, or None to fit the data.
        trail_seconds: seconds of vehicle time of past positions drawn as trails.
        with_commanded: add the "commanded omega: recorded vs recomputed" plot (replay).
    """
    bounds = None
    if extent is not None:
        xmin, xmax, ymin, ymax = extent
        bounds = rrb.VisualBounds2D(x_range=(xmin, xmax), y_range=(-ymax, -ymin))
    trail_range = rrb.VisibleTimeRanges(
        timeline=VEHICLE_TIME,
        start=rrb.TimeRangeBoundary.cursor_relative(seconds=-trail_seconds),
        end=rrb.TimeRangeBoundary.cursor_relative(),
    )
    map_view = rrb.Spatial2DView(
        origin=MAP,
        name="Map (North up, metres ENU)",
        visual_bounds=bounds,
        overrides={TRAILS: trail_range},
    )

    whole_run = rrb.TimeAxis(
        view_range=rrb.TimeRange(
            start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
        )
    )

    def series(origin: str, name: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(origin=origin, name=name, axis_x=whole_run)

    plots = [
        series(DISTANCE, "distance centroid-source (m)"),
        series(SIGMA_CENTROID, "sigma at centroid"),
        series(L_HAT_NORM, "|L_hat|"),
        series(DEGENERACY, "degeneracy (0 = collinear)"),
        series(DELTA, "delta_i heading error (rad)"),
        series(OMEGA, "omega_i commanded (rad/s)"),
        series(ALIVE, "link alive"),
    ]
    if with_commanded:
        plots.append(series(COMMANDED, "omega: recorded vs recomputed (rad/s)"))
    right = rrb.Vertical(
        rrb.Grid(*plots, grid_columns=2),
        rrb.TextLogView(origin=EVENTS, name="events"),
        row_shares=[3, 1],
    )
    return rrb.Blueprint(
        rrb.Horizontal(map_view, right, column_shares=[3, 2]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )
