"""`fly` and `replay`: `fleet run` and `fleet replay` as functions."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from fleet.errors import FleetError
from fleet.mission.spec import Mission
from fleet.playback import session as replays
from fleet.records import Event
from fleet.station import session as flights
from fleet.station.summary import Summary


@dataclass(frozen=True)
class RunResult:
    """One flight: its run folder (run.json, session.tlog, session.rrd, fakes.log) and summary
    (fleet.station.summary.Summary: converged, time_to_source s, final_distance m, ...)."""

    folder: Path
    summary: Summary

    @property
    def converged(self) -> bool:
        return self.summary.converged

    @property
    def tlog(self) -> Path:
        return self.folder / "session.tlog"

    @property
    def recording(self) -> Path:
        return self.folder / "session.rrd"


def fly(mission: Mission, out: str | Path = "runs", *, viewer: bool = False,
        base_port: int | None = None, on_event: Callable[[Event], None] | None = None
        ) -> RunResult:
    """Fly `mission` as `fleet run` does (starting and stopping its fakes when it uses them),
    in a new run folder under `out`. `on_event` receives every event as it happens. Raises
    FleetError (LinkError, MissionError, CommandRejected) for what a user can fix."""
    folder, summary = flights.fly(mission, Path(out), viewer=viewer, base_port=base_port,
                                  on_event=on_event)
    return RunResult(folder, summary)


def replay(tlog: str | Path, out: str | Path | None = None, mission: Mission | None = None, *,
           k_gamma: float | None = None, profile: str | None = None, speed: float = 0.0,
           viewer: bool = False) -> replays.ReplayResult:
    """Rebuild the recording of `tlog` (into `out`, default `<tlog>.replay.rrd`) as `fleet replay`
    does, recomputing the controller with `mission` (default: the one in run.json beside the
    tlog, when there is one) and the what-if `k_gamma` (1/s) or turn `profile`. `tlog` may be
    a run folder: every network's tlog is replayed as one swarm (session.replay.rrd)."""
    tlog = Path(tlog)
    mission = mission if mission is not None else replays.recorded_mission(tlog, None)
    if mission is None and (k_gamma is not None or profile is not None):
        raise FleetError(f"k_gamma/profile need the mission: no run.json beside {tlog}")
    default = tlog / "session.replay.rrd" if tlog.is_dir() else tlog.with_suffix(".replay.rrd")
    target = Path(out) if out is not None else default
    return replays.replay(tlog, target, mission, k_gamma, profile, speed, viewer)
