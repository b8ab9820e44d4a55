"""Rows of the Rerun recording: archetype components, their Arrow form, per-entity columns.

`fleet.recording` builds every row it logs with `row` (one numpy array per component) and logs
it live with one `rr.log`, or holds it in a `Rows` and sends many at once with
`rr.RecordingStream.send_columns`. The Arrow arrays are built here directly: the archetypes'
converters would cost more than the data at 200 vehicles and 20 Hz.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import rerun as rr

from fleet.record import blueprint as bp

_VEC2 = pa.list_(pa.field("item", pa.float32(), nullable=False), 2)


class ArrowBatch:
    """A ready Arrow array as a Rerun component batch (skips the archetypes' converters)."""

    __slots__ = ("array",)

    def __init__(self, array: pa.Array) -> None:
        self.array = array

    def as_arrow_array(self) -> pa.Array:
        return self.array


@dataclass(frozen=True, eq=False)  # identity hash: each is a module constant
class Component:
    """One archetype field: its descriptor, the numpy dtype of its rows, and the Arrow form."""

    descriptor: rr.ComponentDescriptor
    dtype: type
    to_arrow: Callable[[np.ndarray], pa.Array]

    def column(self, rows: list[np.ndarray]) -> rr.ComponentColumn:
        values = self.to_arrow(np.concatenate(rows))
        lengths = [len(r) for r in rows]
        return rr.ComponentColumn(self.descriptor, ArrowBatch(values), lengths=lengths)


def _vec2(values: np.ndarray) -> pa.Array:
    return pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), type=_VEC2)


_STRIP = pa.list_(pa.field("item", _VEC2, nullable=False))


def _segments(values: np.ndarray) -> pa.Array:
    """(E, 2, 2) segments as E line strips of two points each."""
    points = _vec2(np.asarray(values).reshape(-1, 2))
    offsets = pa.array(np.arange(0, 2 * len(values) + 1, 2, dtype=np.int32))
    return pa.ListArray.from_arrays(offsets, points, type=_STRIP)


def _flat(values: np.ndarray) -> pa.Array:
    return pa.array(values)


def _text(values: np.ndarray) -> pa.Array:
    return pa.array(values, type=pa.string())


POSITIONS = Component(rr.Points2D.descriptor_positions(), np.float32, _vec2)
POINT_IDS = Component(rr.Points2D.descriptor_class_ids(), np.uint16, _flat)
ORIGINS = Component(rr.Arrows2D.descriptor_origins(), np.float32, _vec2)
VECTORS = Component(rr.Arrows2D.descriptor_vectors(), np.float32, _vec2)
ARROW_IDS = Component(rr.Arrows2D.descriptor_class_ids(), np.uint16, _flat)
ARROW_COLORS = Component(rr.Arrows2D.descriptor_colors(), np.uint32, _flat)
ELLIPSE_CENTERS = Component(rr.Ellipses2D.descriptor_centers(), np.float32, _vec2)
ELLIPSE_HALF_SIZES = Component(rr.Ellipses2D.descriptor_half_sizes(), np.float32, _vec2)
STRIPS = Component(rr.LineStrips2D.descriptor_strips(), np.float32, _segments)
SCALARS = Component(rr.Scalars.descriptor_scalars(), np.float64, _flat)
TEXT = Component(rr.TextLog.descriptor_text(), object, _text)
LEVEL = Component(rr.TextLog.descriptor_level(), object, _text)


def row(component: Component, values) -> np.ndarray:
    return np.asarray(values, dtype=component.dtype)


def nanos(seconds: list[float]) -> np.ndarray:
    """Seconds -> timedelta64[ns], rounded as `set_time(duration=...)` rounds a float."""
    ns = np.round(np.asarray(seconds, dtype=float) * 1e9).astype(np.int64)
    return ns.astype("timedelta64[ns]")


class Rows:
    """Rows of one entity (one set of components) held for one `send_columns` call."""

    __slots__ = ("entity", "components", "t_vehicle", "t_wall", "values", "held_since")

    def __init__(self, entity: str, components: tuple[Component, ...]) -> None:
        self.entity = entity
        self.components = components
        self.t_vehicle: list[float] = []
        self.t_wall: list[float] = []
        self.values: list[list[np.ndarray]] = [[] for _ in components]
        self.held_since = math.inf  # monotonic wall seconds the oldest row held was added

    def add(self, t_vehicle: float, t_wall: float, values: tuple[np.ndarray, ...]) -> None:
        if not self.t_vehicle:
            self.held_since = time.monotonic()
        self.t_vehicle.append(t_vehicle)
        self.t_wall.append(t_wall)
        for column, v in zip(self.values, values, strict=True):
            column.append(v)

    def send(self, stream: rr.RecordingStream) -> None:
        if not self.t_vehicle:
            return
        stream.send_columns(
            self.entity,
            indexes=[
                rr.TimeColumn(bp.VEHICLE_TIME, duration=nanos(self.t_vehicle)),
                rr.TimeColumn(bp.WALL_TIME, duration=nanos(self.t_wall)),
            ],
            columns=[c.column(rows) for c, rows in zip(self.components, self.values, strict=True)],
        )
        self.t_vehicle, self.t_wall = [], []
        self.values = [[] for _ in self.components]
        self.held_since = math.inf


class Held:
    """The rows a recorder holds, per (entity, components), until they are sent column-wise:
    all at once, only those held since before a time, or one entity's in turn."""

    __slots__ = ("rows", "frames", "_turn")

    def __init__(self) -> None:
        self.rows: dict[tuple[str, tuple[Component, ...]], Rows] = {}
        self.frames = 0  # frames logged since the last send of everything
        self._turn = 0  # the entity whose rows `send_turn` sends next

    def add(self, entity: str, components: tuple[Component, ...], times: tuple[float, float],
            values: tuple[np.ndarray, ...]) -> None:
        rows = self.rows.get((entity, components))
        if rows is None:
            rows = self.rows[(entity, components)] = Rows(entity, components)
        rows.add(*times, values)

    def send(self, stream: rr.RecordingStream, held_before: float | None = None) -> None:
        """Send every entity's rows (only those held since before monotonic `held_before`)."""
        for rows in self.rows.values():
            if held_before is None or rows.held_since <= held_before:
                rows.send(stream)
        if held_before is None:
            self.frames = 0

    def send_turn(self, stream: rr.RecordingStream, entities: int = 1) -> None:
        """Send the rows of the next `entities` entities in turn."""
        held = list(self.rows.values())
        for _ in range(min(entities, len(held))):
            self._turn = (self._turn + 1) % len(held)
            held[self._turn].send(stream)
