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
DELTA_BAND = "series/delta_band"  # p10, median, p90 over the vehicles of each tick
OMEGA_BAND = "series/omega_band"
CENTROID_TRACK = "map/centroid_track"  # the centroid of every tick: the swarm's track
SPREAD = "map/spread"  # a circle of radius D = max |r_i - r_c| around the centroid
ALIVE = "series/links/alive"
ALIVE_BY_NETWORK = "series/links/networks"  # aircraft alive on each network
COMMANDED = "series/commanded"
PREDICTION = "series/prediction_error"  # m, median and p90 of the tick's new reports
# Under consensus (fleet.core.onboard): who hears whom, each aircraft's own m_d^i, and how far
# the estimates are from the central m_d
COMMS_GRAPH = "map/comms"
OWN_M_D = "map/own_m_d"
WORST_ANGLE = "series/consensus/worst_angle"  # degrees, the largest angle m_d^i to central m_d
COMMS_PARTS = "series/consensus/parts"  # connected parts of the comms graph
WIND = "map/wind"  # the swarm's wind estimate, an arrow from the centroid
WIND_SPEED = "series/wind"  # m/s, the estimate's speed and the aircraft's spread about it
EVENTS = "events"

VEHICLE_TIME = "vehicle_time"
WALL_TIME = "wall_time"


def default_blueprint(
    extent: tuple[float, float, float, float] | None,
    *,
    trail_seconds: float = 30.0,
    with_commanded: bool = False,
    banded: bool = False,
    networks: bool = False,
    consensus: bool = False,
) -> rrb.Blueprint:
    """Layout: the North-up map on the left, time series and the event log on the right.

    Args:
        extent: (xmin, xmax, ymin, ymax) metres ENU the map opens on, or None to fit the data.
        trail_seconds: seconds of vehicle time of past positions drawn as trails.
        with_commanded: add the "commanded omega: recorded vs recomputed" plot (replay).
        banded: a large swarm: delta_i and omega_i as bands (median and p10-p90 over the
            vehicles), each vehicle's own series in a tab beside the band.
        networks: plot the aircraft alive on each MAVLink network.
        consensus: plot the largest angle of any m_d^i to the central m_d and the comms
            graph's parts (each vehicle its own m_d, fleet.core.onboard).
    """
    map_view = _map_view(extent, trail_seconds)
    plots = _plots(with_commanded=with_commanded, banded=banded, networks=networks,
                   consensus=consensus)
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


def _plots(*, with_commanded: bool, banded: bool, networks: bool, consensus: bool) -> list:
    """The time-series views of default_blueprint, in the order they are laid out."""
    whole_run = rrb.TimeAxis(
        view_range=rrb.TimeRange(
            start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
        )
    )

    def series(origin: str, name: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(origin=origin, name=name, axis_x=whole_run)

    def per_vehicle(origin: str, band: str, name: str):
        if not banded:
            return series(origin, name)
        return rrb.Tabs(series(band, f"{name}: p10, median, p90"), series(origin, name))

    plots = [
        series(DISTANCE, "distance centroid-source (m)"),
        series(SIGMA_CENTROID, "sigma at centroid"),
        series(L_HAT_NORM, "|L_hat|"),
        series(DEGENERACY, "degeneracy (0 = collinear)"),
        per_vehicle(DELTA, DELTA_BAND, "delta_i heading error (rad)"),
        per_vehicle(OMEGA, OMEGA_BAND, "omega_i commanded (rad/s)"),
        series(ALIVE_BY_NETWORK, "aircraft alive per network") if networks
        else series(ALIVE, "link alive"),
        series(PREDICTION, "prediction error of new reports (m): median, p90"),
        series(WIND_SPEED, "wind estimate (m/s): speed, spread"),
    ]
    if consensus:
        plots += [series(WORST_ANGLE, "largest angle m_d^i to central m_d (deg)"),
                  series(COMMS_PARTS, "comms graph: connected parts")]
    if with_commanded:
        plots.append(series(COMMANDED, "omega: recorded vs recomputed (rad/s)"))
    return plots


def _map_view(extent: tuple[float, float, float, float] | None, trail_seconds: float
              ) -> rrb.Spatial2DView:
    """The North-up map on `extent` (or fitted), trails of `trail_seconds`, the centroid's
    whole track up to the cursor."""
    bounds = None
    if extent is not None:
        xmin, xmax, ymin, ymax = extent
        bounds = rrb.VisualBounds2D(x_range=(xmin, xmax), y_range=(-ymax, -ymin))
    trail_range = rrb.VisibleTimeRanges(
        timeline=VEHICLE_TIME,
        start=rrb.TimeRangeBoundary.cursor_relative(seconds=-trail_seconds),
        end=rrb.TimeRangeBoundary.cursor_relative(),
    )
    return rrb.Spatial2DView(
        origin=MAP,
        name="Map (North up, metres ENU)",
        visual_bounds=bounds,
        overrides={TRAILS: trail_range, CENTROID_TRACK: rrb.VisibleTimeRanges(
            timeline=VEHICLE_TIME, start=rrb.TimeRangeBoundary.infinite(),
            end=rrb.TimeRangeBoundary.cursor_relative())},
    )
