"""Read a fleet `.rrd` back into numpy: for tests and for comparing a replay with a live run.

Uses rerun's own reader (`rerun.chunk.RrdReader`), so it reads files cut short by a crash too.
Map positions come back in ENU metres (the recorder logs (east, -north) for a North-up view).
Times are seconds on the chosen timeline ("vehicle_time" or "wall_time").
"""

from __future__ import annotations

import warnings
from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader

from fleet.errors import FleetError
from fleet.record import blueprint as bp

_FLIP = np.array([1.0, -1.0])


def _key(entity: str) -> str:
    return "/" + entity.strip("/")


def _rows(column: pa.Array) -> list[np.ndarray]:
    """Split a list-typed Arrow column into one numpy array per row (empty where null)."""
    lengths = column.value_lengths().fill_null(0).to_numpy(zero_copy_only=False)
    values = column.flatten()
    if pa.types.is_fixed_size_list(values.type):
        width = values.type.list_size
        flat = values.flatten().to_numpy(zero_copy_only=False).reshape(-1, width)
    else:
        flat = values.to_numpy(zero_copy_only=False)
    return np.split(flat, np.cumsum(lengths)[:-1]) if len(lengths) else []


class RrdRecording:
    """All chunks of one recording in an `.rrd`, grouped by entity path."""

    def __init__(self, path: Path) -> None:
        """Load `path`; raise FleetError if it is missing or not a Rerun recording.

        `complete` is False for a file whose writer died before closing it (no footer).
        """
        self.path = Path(path)
        if not self.path.is_file():
            raise FleetError(f"{self.path}: no such recording file")
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                reader = RrdReader(str(self.path))
            # A writer killed before close() leaves no footer; rerun still streams the chunks.
            self.complete = not any("no footer" in str(w.message) for w in caught)
            self.blueprint_count = len(reader.blueprints())
            chunks = reader.stream().to_chunks()
        except Exception as exc:  # rerun raises plain ValueError/OSError with its own text
            raise FleetError(f"{self.path}: not a readable Rerun recording ({exc})") from exc
        self._chunks: dict[str, list] = defaultdict(list)
        for chunk in chunks:
            self._chunks[chunk.entity_path].append(chunk)

    @property
    def entities(self) -> set[str]:
        """Entity paths with data, without the leading slash (e.g. "map/vehicles")."""
        return {path.lstrip("/") for path in self._chunks if not path.startswith("/__")}

    def components(self, entity: str, *, static: bool = False) -> set[str]:
        """Names of the components logged to `entity` ("Points2D:positions", ...), temporal
        ones by default, else the static ones."""
        return {
            name
            for chunk in self._chunks.get(_key(entity), [])
            if chunk.is_static == static
            for name in chunk.to_record_batch().schema.names
            if ":" in name
        }

    def component(
        self, entity: str, component: str, timeline: str = bp.VEHICLE_TIME
    ) -> tuple[np.ndarray, list[np.ndarray]]:
        """Temporal rows of one component, sorted by time.

        Returns:
            times: (T,) seconds on `timeline`.
            rows: T numpy arrays, the component's values at each time (as logged).
        """
        times: list[np.ndarray] = []
        rows: list[np.ndarray] = []
        for chunk in self._chunks.get(_key(entity), []):
            if chunk.is_static or timeline not in chunk.timeline_names:
                continue
            batch = chunk.to_record_batch()
            if component not in batch.schema.names:
                continue
            column = batch.column(component)
            present = np.asarray(column.is_valid().to_numpy(zero_copy_only=False))
            t = batch.column(timeline).cast(pa.int64()).to_numpy(zero_copy_only=False) / 1e9
            times.append(t[present])
            rows.extend(r for r, ok in zip(_rows(column), present, strict=True) if ok)
        if not times:
            return np.zeros(0), []
        t = np.concatenate(times)
        order = np.argsort(t, kind="stable")
        return t[order], [rows[i] for i in order]

    def static(self, entity: str, component: str) -> np.ndarray | None:
        """The latest static value of a component, or None when it was never logged static."""
        value = None
        for chunk in self._chunks.get(_key(entity), []):
            if chunk.is_static:
                batch = chunk.to_record_batch()
                if component in batch.schema.names:
                    value = _rows(batch.column(component))[-1]
        return value

    def points(
        self, entity: str = bp.VEHICLES, timeline: str = bp.VEHICLE_TIME
    ) -> tuple[np.ndarray, list[np.ndarray]]:
        """Positions of a Points2D entity: times (T,) seconds, T arrays (N_t, 2) metres ENU."""
        times, rows = self.component(entity, "Points2D:positions", timeline)
        return times, [r.astype(float) * _FLIP for r in rows]

    def class_ids(
        self, entity: str = bp.VEHICLES, timeline: str = bp.VEHICLE_TIME
    ) -> tuple[np.ndarray, list[np.ndarray]]:
        """System ids logged with each frame of a Points2D entity: times (T,), T arrays (N_t,)."""
        times, rows = self.component(entity, "Points2D:class_ids", timeline)
        return times, [r.astype(int) for r in rows]

    def scalars(
        self, entity: str, timeline: str = bp.VEHICLE_TIME
    ) -> tuple[np.ndarray, np.ndarray]:
        """A series entity: times (T,) seconds and values (T, K), NaN-padded to the widest row."""
        times, rows = self.component(entity, "Scalars:scalars", timeline)
        width = max((len(r) for r in rows), default=0)
        values = np.full((len(rows), width), np.nan)
        for i, r in enumerate(rows):
            values[i, : len(r)] = r
        return times, values

    def series_names(self, entity: str) -> list[str]:
        """Names of the series in a per-vehicle entity ("v<id>", ...), in slot order."""
        names = self.static(entity, "SeriesLines:names")
        return [] if names is None else [str(n) for n in names]

    def vehicle_series(
        self, entity: str, timeline: str = bp.VEHICLE_TIME
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A per-vehicle series: times (T,), system ids (K,) and values (T, K), NaN when absent."""
        times, values = self.scalars(entity, timeline)
        ids = np.array([int(n.split()[0].lstrip("v")) for n in self.series_names(entity)], int)
        return times, ids[: values.shape[1]], values[:, : len(ids)]

    def text_log(
        self, entity: str = bp.EVENTS, timeline: str = bp.VEHICLE_TIME
    ) -> tuple[np.ndarray, list[str], list[str]]:
        """Events: times (T,) seconds, their texts and levels ("INFO", "WARN", "ERROR")."""
        times, texts = self.component(entity, "TextLog:text", timeline)
        _, levels = self.component(entity, "TextLog:level", timeline)
        return times, [str(t[0]) for t in texts], [str(v[0]) for v in levels]


def read_points(
    path: Path, entity: str = bp.VEHICLES, timeline: str = bp.VEHICLE_TIME
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Positions of a Points2D entity in `path`: times (T,) seconds, T arrays (N_t, 2) ENU m."""
    return RrdRecording(path).points(entity, timeline)


def read_scalars(
    path: Path, entity: str, timeline: str = bp.VEHICLE_TIME
) -> tuple[np.ndarray, np.ndarray]:
    """A series entity in `path`: times (T,) seconds and values (T, K)."""
    return RrdRecording(path).scalars(entity, timeline)
