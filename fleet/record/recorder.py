"""The Rerun recorder: one `.rrd` per session, logged from the station's frames.

This is the thin edge where the swarm's state becomes Rerun data (only `fleet.record` imports
rerun). Every quantity is one entity, logged once per frame for all vehicles together: one
`rr.log` costs tens of microseconds, so a per-vehicle call would not scale to 200 aircraft at
20 Hz. The static map and the entities' looks are `fleet.record.scene`'s; map points are logged
as (east, -north) to keep North up.

Per-vehicle time series (delta, omega, link state) are one `rr.Scalars` batch per frame, one
series per vehicle. Rerun matches series by their index in the batch, so each system id keeps
a stable slot for the whole recording and absent vehicles are NaN in theirs.

Two ways to send the same rows: live (default), for a viewer that shows the flight as it comes,
and batched (`batch=True`, replay as fast as possible). Live, the map entities and the events are
one `rr.log` each per frame, the plots' series (`rr.Scalars`) are held and sent column-wise, one
entity's rows per frame in turn: a tick of a large swarm is a few Rerun calls, never one per
entity. Batched, every row is held and sent with `rr.send_columns` every `batch_frames` frames.
Rows held a second go out at the next record, all on flush/close; both ways build each row with
the same code (`Rows`), so the `.rrd` holds the same rows, times and values; only chunks differ.
"""

from __future__ import annotations

import logging
import math
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr

from fleet.errors import FleetError
from fleet.record import blueprint as bp
from fleet.record import scene
from fleet.record.config import RecorderConfig
from fleet.record.onboard import OnboardLog
from fleet.record.rows import (
    ARROW_COLORS,
    ARROW_IDS,
    ELLIPSE_CENTERS,
    ELLIPSE_HALF_SIZES,
    LEVEL,
    ORIGINS,
    POINT_IDS,
    POSITIONS,
    SCALARS,
    TEXT,
    VECTORS,
    ArrowBatch,
    Component,
    Held,
    row,
)
from fleet.record.viewer import free_port, spawn_live_viewer
from fleet.records import LINK_PERIOD, ControlFrame, Event, LinkFrame

log = logging.getLogger(__name__)

FLUSH_INTERVAL = 1.0  # wall seconds rows are held at most: a crash loses at most about this much
BATCH_FRAMES = 256  # frames held per send in batched mode (about 26 s of a 10 Hz run)
# Live, one series entity's held rows go out per frame in turn: with the dozen series of a
# large swarm each plot is about a dozen frames (0.6 s at 20 Hz) behind the map.
SERIES_FRAMES = 1

MAX_FLEET_ID = 1 << 16  # fleet ids (fleet.link.network) are drawn as uint16 class ids

_LEVELS = {"info": rr.TextLogLevel.INFO, "warn": rr.TextLogLevel.WARN,
           "error": rr.TextLogLevel.ERROR}  # fmt: skip
_SERIES = (SCALARS,)  # the components of a plot's series: held and sent column-wise, live too
_M_D_COLORS = {True: 0xFFFFFFFF, False: 0x969696FF}  # RGBA; grey: m_d is the held previous one


class Recorder:
    """Writes a session's frames, link states and events to a Rerun `.rrd` (and a live viewer).

    Timelines: "vehicle_time" (seconds of vehicle/simulation time since the mission started) and
    "wall_time" (seconds of wall-clock time since the mission started). Use as a context manager
    or call `close()`; rows are held a second at most, Rerun's batcher writes what it was sent
    within 0.2 s, and everything is flushed on close, so a crash or Ctrl-C loses at most about
    the last second (batched or not).
    """

    def __init__(
        self,
        path: Path,
        config: RecorderConfig | None = None,
        *,
        recording_name: str,
        application_id: str = "fleet",
        viewer: bool = False,
        batch: bool = False,
        batch_frames: int = BATCH_FRAMES,
    ) -> None:
        """Open the recording and log the static map.

        Args:
            path: the `.rrd` file to write (its folder must exist).
            config: the map (field, extent, source, epsilon) and the trails' length.
            recording_name: shown in the viewer, e.g. "gaussian-5 2026-01-01 12:00".
            application_id: Rerun application id; the viewer keys blueprints by it.
            viewer: also serve the recording live over gRPC on 127.0.0.1 and, when there is a
                display, open a Rerun viewer on it; otherwise `viewer_note` says how to
                connect. Saving never depends on the viewer.
            batch: hold rows and send them column-wise every `batch_frames` frames and at least
                every second of wall time: several times cheaper per frame, for replay as fast
                as possible; a live viewer then sees the data in bursts.
            batch_frames: frames per batch when `batch` is set.
        """
        self.path = Path(path)
        self.config = config = RecorderConfig() if config is None else config
        self.batch = batch
        self._batch_frames = max(1, int(batch_frames))
        self._held = Held()
        self._arrow_of: dict[tuple[int, Callable], tuple[np.ndarray, pa.Array]] = {}
        self.extent = config.map_extent
        try:  # fail in one line before Rerun starts, not in its sink
            self.path.open("wb").close()
        except OSError as exc:
            raise FleetError(f"cannot write the recording {self.path}: {exc.strerror}") from None
        self._stream = rr.RecordingStream(application_id, recording_id=None)
        self._stream.set_log_time_enabled(False)  # our own timelines carry the time
        self._blueprint = self._layout(with_commanded=False)
        self._open_sinks(viewer)
        self._stream.send_recording_name(recording_name)
        self._slot = np.full(MAX_FLEET_ID, -1, dtype=np.int64)  # fleet id -> series index
        self._slot_ids: list[int] = []
        self._commanded_labels: set[str] = set()
        self._clock0 = time.monotonic()
        self._last_flush = self._clock0
        self._last_times: tuple[float, float] | None = None  # (t_vehicle, t_wall) of a frame
        self._first_times: tuple[float, float] | None = None
        self._next_links = -math.inf  # vehicle time the next periodic link record is due
        self._arrow = scene.arrow_length(self.extent, config.vehicles)  # metres an arrow
        self._closed = False
        self._m_d_valid: bool | None = None
        self._onboard = OnboardLog(2.0 * self._arrow)  # each vehicle's own m_d, if it has one
        scene.log_static_map(self._stream, config)
        scene.log_styles(self._stream, config.networks if config.banded else (), config.consensus)

    def _layout(self, with_commanded: bool):
        """The default blueprint of this recording (see fleet.record.blueprint)."""
        cfg = self.config
        return bp.default_blueprint(self.extent, trail_seconds=cfg.trail_seconds,
                                    with_commanded=with_commanded, banded=cfg.banded,
                                    networks=cfg.banded, consensus=cfg.consensus)

    def _open_sinks(self, viewer: bool) -> None:
        """File sink always; with `viewer`, also a local gRPC server the viewer connects to.

        Serving (rather than pushing to a spawned viewer) means a viewer that fails to start or
        is closed mid-run never blocks or breaks the recording: the server just keeps serving.
        """
        self.viewer_note: str | None = None
        self._viewer: subprocess.Popen | None = None
        sinks: list = [rr.FileSink(str(self.path))]
        server = None
        if viewer:
            server = rr.GrpcServerSink(
                bind_ip="127.0.0.1", port=free_port(), server_memory_limit="512MiB"
            )
            sinks.append(server)
        try:
            self._stream.set_sinks(*sinks, default_blueprint=self._blueprint)
        except RuntimeError as exc:  # the file cannot be created
            raise FleetError(f"cannot write the recording {self.path}: {exc}") from None
        if server is None:
            return
        self._viewer, self.viewer_note = spawn_live_viewer(server.uri, self.path)
        if self.viewer_note:
            log.warning(self.viewer_note)

    def _times(self, t_vehicle: float, t_wall: float | None = None) -> tuple[float, float]:
        """(vehicle, wall) seconds of a record; live, also the stream's time for its rows."""
        t_vehicle = float(t_vehicle)
        t_wall = self._estimate_wall(t_vehicle) if t_wall is None else float(t_wall)
        if not self.batch:
            self._arrow_of.clear()
            self._stream.set_time(bp.VEHICLE_TIME, duration=t_vehicle)
            self._stream.set_time(bp.WALL_TIME, duration=t_wall)
        return t_vehicle, t_wall

    def _emit(
        self,
        times: tuple[float, float],
        entity: str,
        components: tuple[Component, ...],
        *values: np.ndarray,
    ) -> None:
        """One row of `entity`: logged now (live, but for a series) or held for the next send."""
        if not self.batch and components != _SERIES:
            batches = [self._described(c, v) for c, v in zip(components, values, strict=True)]
            self._stream.log(entity, batches)
            return
        self._held.add(entity, components, times, values)

    def _described(self, component: Component, values: np.ndarray) -> rr.DescribedComponentBatch:
        """`values` as a component batch, converted once per record however many entities
        share it (positions and ids go to the vehicles, trails and headings)."""
        key = (id(values), component.to_arrow)
        cached = self._arrow_of.get(key)
        if cached is None:  # the cache holds `values` too, so its id is not reused meanwhile
            cached = self._arrow_of[key] = (values, component.to_arrow(values))
        return rr.DescribedComponentBatch(ArrowBatch(cached[1]), component.descriptor)

    def _estimate_wall(self, t_vehicle: float) -> float:
        """Wall time of a non-frame record: from the frames' clock rate, else the recorder's."""
        if self._last_times is None:
            return time.monotonic() - self._clock0
        (v0, w0), (v1, w1) = self._first_times, self._last_times
        rate = (w1 - w0) / (v1 - v0) if v1 > v0 else 1.0  # wall seconds per vehicle second
        return w1 + (t_vehicle - v1) * rate

    def _slots(self, ids: np.ndarray) -> np.ndarray:
        """Stable series index of each id; new ids get the next slots and named series."""
        ids = np.asarray(ids, dtype=np.int64)
        slots = self._slot[ids]
        if (slots < 0).any():
            for sysid in dict.fromkeys(ids[slots < 0].tolist()):
                self._slot[sysid] = len(self._slot_ids)
                self._slot_ids.append(sysid)
            self._announce_vehicles()
            slots = self._slot[ids]
        return slots

    def _announce_vehicles(self) -> None:
        known = np.array(self._slot_ids)
        names = [f"v{i}" for i in self._slot_ids]
        colors = scene.vehicle_colors(known)
        self._stream.log(
            bp.MAP,
            rr.AnnotationContext(
                [
                    rr.ClassDescription(info=(int(i), n, tuple(int(c) for c in rgb)))
                    for i, n, rgb in zip(known, names, colors, strict=True)
                ]
            ),
            static=True,
        )
        for entity in (bp.DELTA, bp.OMEGA, bp.ALIVE):
            self._stream.log(entity, rr.SeriesLines(names=names, colors=colors), static=True)
        self._stream.log(
            bp.ALIVE, rr.SeriesLines.from_fields(interpolation_mode="StepAfter"), static=True
        )
        for label in self._commanded_labels:
            scene.log_commanded_names(self._stream, label, self._slot_ids)

    def _per_slot(self, slots: np.ndarray, values: np.ndarray) -> np.ndarray:
        out = np.full(len(self._slot_ids), np.nan)
        out[slots] = values
        return out

    def log_frame(self, frame: ControlFrame) -> None:
        """Log one control tick: map entities and time series, all vehicles in one call each.

        Positions are metres ENU, headings radians CCW from East, times seconds (see
        `fleet.frames.ControlFrame`). Vehicles are drawn with label "v<id>" and class id = sysid.
        """
        if self._first_times is None:
            self._first_times = (frame.t_vehicle, frame.t_wall)
        self._last_times = (frame.t_vehicle, frame.t_wall)
        at = self._times(frame.t_vehicle, frame.t_wall)
        ids = np.asarray(frame.ids, dtype=np.int64)
        slots = self._slots(ids)
        class_ids = ids.astype(np.uint16)
        p = (np.asarray(frame.positions, dtype=float) * scene.FLIP).astype(np.float32)
        headings = np.asarray(frame.headings, dtype=float)
        arrows = self._arrow * np.stack([np.cos(headings), -np.sin(headings)], axis=-1)
        c = (np.asarray(frame.centroid, dtype=float) * scene.FLIP).astype(np.float32).reshape(1, 2)
        m_d = (2.5 * self._arrow * np.asarray(frame.m_d, dtype=float) * scene.FLIP).reshape(1, 2)
        emit = self._emit
        emit(at, bp.VEHICLES, (POSITIONS, POINT_IDS), p, class_ids)
        emit(at, bp.TRAILS, (POSITIONS, POINT_IDS), p, class_ids)
        emit(at, bp.HEADINGS, (ORIGINS, VECTORS, ARROW_IDS), p, arrows.astype(np.float32),
             class_ids)
        emit(at, bp.CENTROID, (POSITIONS,), c)
        emit(at, bp.M_D, (ORIGINS, VECTORS), c, m_d.astype(np.float32))
        if self.config.banded:  # a large swarm: its track, spread and bands
            emit(at, bp.CENTROID_TRACK, (POSITIONS,), c)
            radius = scene.spread(frame.positions, frame.centroid)
            emit(at, bp.SPREAD, (ELLIPSE_CENTERS, ELLIPSE_HALF_SIZES), c,
                 np.full((1, 2), radius, dtype=np.float32))
            emit(at, bp.DELTA_BAND, (SCALARS,), scene.band(frame.delta))
            emit(at, bp.OMEGA_BAND, (SCALARS,), scene.band(frame.omega))
        if frame.m_d_valid != self._m_d_valid:
            self._m_d_valid = bool(frame.m_d_valid)
            emit(at, bp.M_D, (ARROW_COLORS,), row(ARROW_COLORS, [_M_D_COLORS[self._m_d_valid]]))
        l_hat_norm = float(np.hypot(*frame.l_hat))
        for entity, value in (
            (bp.DISTANCE, frame.distance_to_source),
            (bp.SIGMA_CENTROID, frame.sigma_centroid),
            (bp.L_HAT_NORM, l_hat_norm),
            (bp.DEGENERACY, frame.degeneracy),
            (bp.FEED_FORWARD, frame.feed_forward),
            (bp.SEARCHING, float(frame.searching)),
        ):
            emit(at, entity, (SCALARS,), row(SCALARS, [value]))
        emit(at, bp.DELTA, (SCALARS,), self._per_slot(slots, frame.delta))
        emit(at, bp.OMEGA, (SCALARS,), self._per_slot(slots, frame.omega))
        if frame.own_m_d is not None:
            self._onboard.log(emit, at, frame, p, class_ids)
        scene.log_wind(emit, at, frame, c)
        self._held.frames += 1
        if not self.batch:
            self._held.send_turn(self._stream, SERIES_FRAMES)
        self._maybe_flush()

    def links_due(self, t_vehicle: float) -> bool:
        """Whether the periodic link-state record is due at `t_vehicle` seconds (one every
        LINK_PERIOD of vehicle time); True schedules the next. Changes are logged whenever."""
        if t_vehicle < self._next_links:
            return False
        self._next_links = t_vehicle + LINK_PERIOD
        return True

    def log_links(self, frame: LinkFrame) -> None:
        """Log every known vehicle's link state (1 alive, 0 lost) at `frame.t_vehicle` seconds."""
        at = self._times(frame.t_vehicle)
        slots = self._slots(frame.ids)
        alive = np.asarray(frame.alive, dtype=float)
        self._emit(at, bp.ALIVE, (SCALARS,), self._per_slot(slots, alive))
        if self.config.banded:
            counts = scene.alive_per_network(frame.ids, frame.alive, self.config.networks)
            self._emit(at, bp.ALIVE_BY_NETWORK, (SCALARS,), counts)
        self._maybe_flush()

    def log_event(self, event: Event) -> None:
        """Log one event line to the text log at `event.t_vehicle` seconds, with its level."""
        at = self._times(event.t_vehicle)
        text = event.text if event.vehicle is None else f"[v{event.vehicle}] {event.text}"
        level = _LEVELS.get(event.level, rr.TextLogLevel.INFO)
        self._emit(at, bp.EVENTS, (TEXT, LEVEL), row(TEXT, [text]), row(LEVEL, [str(level)]))
        self._maybe_flush()

    def log_prediction(self, t_vehicle: float, distances: np.ndarray) -> None:
        """The median and p90 (m) of how far the tick's new reports landed from their
        predictions (fleet.core.predict), under series/prediction_error."""
        if len(distances):
            self._emit(self._times(t_vehicle), bp.PREDICTION, (SCALARS,),
                       np.percentile(distances, (50.0, 90.0)))

    def log_commanded(
        self, t_vehicle: float, ids: np.ndarray, omega: np.ndarray, label: str = "recorded"
    ) -> None:
        """Log turn rates commanded at `t_vehicle` seconds under `series/commanded/<label>`.

        Args:
            t_vehicle: seconds of vehicle time since the mission started.
            ids: (N,) system ids.
            omega: (N,) rad/s counter-clockwise turn rates.
            label: "recorded" (decoded from the sent commands) or "recomputed" (the controller
                re-run on recorded telemetry); one series per vehicle and label.
        """
        if not self._commanded_labels:
            self._blueprint = self._layout(with_commanded=True)
            self._stream.send_blueprint(self._blueprint)
        at = self._times(t_vehicle)
        slots = self._slots(ids)
        if label not in self._commanded_labels:
            self._commanded_labels.add(label)
            scene.log_commanded_names(self._stream, label, self._slot_ids)
        values = self._per_slot(slots, np.asarray(omega, dtype=float))
        self._emit(at, f"{bp.COMMANDED}/{label}", (SCALARS,), values)
        self._maybe_flush()

    def _maybe_flush(self) -> None:
        # Rerun's batcher thread hands what it was sent to the file every 0.2 s on its own; a
        # stream flush from here, even one not waited for, waits for that thread: 10-15 ms of
        # wall time once a second at N = 1000 on a loaded machine (bench/tick_cost.py). Live,
        # only rows held a second go (a slow tick rate's): all at once would make a slow tick.
        now = time.monotonic()
        full = self.batch and self._held.frames >= self._batch_frames
        if full or now - self._last_flush >= FLUSH_INTERVAL:
            self._held.send(self._stream, None if full or self.batch else now - FLUSH_INTERVAL)
            self._last_flush = now

    def flush(self, *, wait: bool = True) -> None:
        """Write everything logged so far to the file; with wait=False only start doing so
        (which still waits for Rerun's batcher thread: the control loop does not call it).
        Held rows are sent first."""
        self._held.send(self._stream)
        self._stream.flush(timeout_sec=1e38 if wait else 0.0)
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Flush and close the file (and the live viewer connection). Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self._held.send(self._stream)
        self._stream.flush()
        self._stream.disconnect()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
