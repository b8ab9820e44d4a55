"""What a recording shows of consensus (fleet.core.onboard): who hears whom, each aircraft's own
m_d^i, the largest angle of any m_d^i to the central m_d, and the comms graph's parts.

The graph is drawn as line segments between the pairs that hear each other, at most every
GRAPH_PERIOD s of vehicle time and at most MAX_EDGES of them (a complete graph of a thousand
aircraft has half a million: the shortest are drawn): it moves with the swarm, slowly against
the ticks, and drawing it at 20 Hz would cost more than the rest of the frame.
"""

from __future__ import annotations

import numpy as np

from fleet.record import blueprint as bp
from fleet.record import scene
from fleet.record.rows import ARROW_IDS, ORIGINS, SCALARS, STRIPS, VECTORS, row
from fleet.records import ControlFrame

GRAPH_PERIOD = 0.5  # s of vehicle time between drawings of the graph
MAX_EDGES = 5000  # segments a drawing holds at most


class OnboardLog:
    """Logs the consensus part of the frames, arrows `arrow` metres long."""

    def __init__(self, arrow: float) -> None:
        self.arrow = arrow
        self._next_graph = -np.inf

    def log(self, emit, at: tuple[float, float], frame: ControlFrame, points: np.ndarray,
            class_ids: np.ndarray) -> None:
        """Log `frame`'s own m_d^i (from the map `points`, (N, 2) float32 already flipped) and
        its graph when due, with `emit` (the recorder's) at times `at`."""
        own = np.nan_to_num(np.asarray(frame.own_m_d, dtype=float)) * scene.FLIP * self.arrow
        emit(at, bp.OWN_M_D, (ORIGINS, VECTORS, ARROW_IDS), points, own.astype(np.float32),
             class_ids)
        emit(at, bp.WORST_ANGLE, (SCALARS,), row(SCALARS, [np.degrees(frame.worst_angle)]))
        emit(at, bp.COMMS_PARTS, (SCALARS,), row(SCALARS, [frame.comms_parts]))
        if at[0] < self._next_graph or frame.comms_edges is None:
            return
        self._next_graph = at[0] + GRAPH_PERIOD
        edges = np.asarray(frame.comms_edges, dtype=np.intp).reshape(-1, 2)
        segments = points[edges]  # (E, 2, 2)
        if len(segments) > MAX_EDGES:
            d = segments[:, 1] - segments[:, 0]
            keep = np.argpartition(np.einsum("ei,ei->e", d, d), MAX_EDGES)[:MAX_EDGES]
            segments = segments[np.sort(keep)]
        emit(at, bp.COMMS_GRAPH, (STRIPS,), segments.astype(np.float32))
