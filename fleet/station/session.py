"""One run of a mission, end to end: run folder, fakes, link, tlog, recorder, station, manifest.

Everything opened here is closed in reverse order however the run ends (summary, error,
Ctrl-C or SIGTERM), so the tlog and the recording are complete up to the last packet and
run.json says how the run ended.
"""

from __future__ import annotations

import contextlib
import json
import math
import platform
import signal
import time
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

import numpy as np

from fleet import __version__
from fleet.errors import FleetError
from fleet.mission.spec import Mission
from fleet.sim.swarms import layout
from fleet.station.station import Station, Summary

MANIFEST = "run.json"


def run_folder(out: Path, name: str) -> Path:
    """A new folder out/<name>-<UTC timestamp>[-k]; created with its parents."""
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    out = Path(out)
    for k in range(1000):
        path = out / (f"{name}-{stamp}" + (f"-{k}" if k else ""))
        try:
            path.mkdir(parents=True)
            return path
        except FileExistsError:
            continue
        except OSError as exc:
            raise FleetError(f"cannot create the run folder in {out}: {exc.strerror}") from None
    raise FleetError(f"cannot create a new run folder in {out}")


def start_positions(mission: Mission) -> tuple[np.ndarray, np.ndarray]:
    """Initial positions (N, 2) metres ENU and headings (N,) rad of the mission's fakes."""
    s = mission.swarm
    headings = np.radians(s.headings_deg) if s.headings_deg else None
    return layout(s.count, s.layout, s.centre, s.radius, s.seed,
                  s.positions if s.layout == "explicit" else None, headings)


def known_start(mission: Mission) -> np.ndarray:
    """Where the swarm is known to start, (K, 2) metres ENU: the fakes' start positions, or
    for aircraft that start wherever they are, the swarm's nominal centre."""
    if mission.vehicles.kind == "fake":
        return start_positions(mission)[0]
    return np.array([mission.swarm.centre])


def map_extent(mission: Mission) -> tuple[float, float, float, float]:
    """A map extent (xmin, xmax, ymin, ymax) metres around the swarm's start and the source."""
    positions = known_start(mission)
    field = mission.build_field()
    if field.extent is not None:
        return tuple(field.extent)
    pts = [np.asarray(positions).reshape(-1, 2)]
    if field.source is not None:
        pts.append(np.asarray(field.source).reshape(1, 2))
    pts = np.concatenate(pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.25 * max(float(np.max(hi - lo)), 200.0)
    return (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad)


def _versions() -> dict[str, str]:
    out = {"fleet": __version__, "python": platform.python_version()}
    for pkg in ("pymavlink", "rerun-sdk", "numpy", "scipy"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            out[pkg] = metadata.version(pkg)
    return out


def _write_manifest(path: Path, manifest: dict) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(manifest, indent=2, default=_json_default) + "\n")
    tmp.replace(path)


def _json_default(value):
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _clean(value):
    """Replace non-finite floats (inf/nan are not JSON) by None, recursively."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


class _Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C so every file is closed."""


def _on_sigterm(signum, frame):
    raise _Terminated()


def fly(
    mission: Mission,
    out: Path,
    viewer: bool = False,
    base_port: int | None = None,
    on_event=None,
) -> tuple[Path, Summary]:
    """Fly `mission`, writing a new run folder under `out`. Returns (run folder, summary).

    Raises FleetError (LinkError, MissionError) for what a user can fix; KeyboardInterrupt on
    Ctrl-C or SIGTERM after closing every file.
    """
    from fleet.link.clock import VehicleClock
    from fleet.link.link import Link
    from fleet.link.tlog import TlogWriter
    from fleet.record.recorder import Recorder
    from fleet.station.fakes import FakeFleet, fake_launch

    field = mission.build_field()
    run_dir = run_folder(out, mission.name)
    manifest: dict = {
        "mission": mission.name,
        "mission_file": str(mission.path) if mission.path else None,
        "mission_text": mission.text,
        "versions": _versions(),
        "seeds": {"swarm": mission.swarm.seed, "sensor": mission.sensor.seed},
        "started": datetime.now(UTC).isoformat(),
        "ended": None,
        "status": "running",
        "files": {"recording": "session.rrd", "tlog": "session.tlog"},
    }
    manifest_path = run_dir / MANIFEST
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    summary = None
    try:
        with contextlib.ExitStack() as stack:
            v = mission.vehicles
            if v.kind == "fake":
                positions, headings = start_positions(mission)
                launch = fake_launch(mission, positions, headings, run_dir / "fakes.log",
                                     base_port)
                manifest["fakes"] = {"argv": list(launch.argv[1:]), "log": "fakes.log"}
                endpoints = launch.endpoints
            else:
                endpoints = v.endpoints
            manifest["endpoints"] = list(endpoints)
            _write_manifest(manifest_path, manifest)
            fakes = stack.enter_context(FakeFleet(launch)) if v.kind == "fake" else None
            tlog = stack.enter_context(TlogWriter(run_dir / "session.tlog"))
            source = field.source
            recorder = stack.enter_context(Recorder(
                run_dir / "session.rrd",
                recording_name=f"{mission.name} {manifest['started'][:19]}",
                field=field, extent=map_extent(mission),
                source=None if source is None else (float(source[0]), float(source[1])),
                epsilon=mission.run.epsilon, viewer=viewer,
                trail_seconds=mission.run.duration,  # the whole flight path stays on the map
            ))
            if recorder.viewer_note:
                print(recorder.viewer_note)
            # The fakes' speed-up is known; SITL's or a real aircraft's is measured.
            clock = VehicleClock(initial_rate=v.speedup if v.kind == "fake" else 1.0)
            link = stack.enter_context(Link(
                endpoints, origin=(v.home[0], v.home[1]), tlog=tlog, clock=clock,
                roll_limit=math.radians(v.roll_limit_deg),
            ))
            station = Station(mission, link, recorder, expected=len(endpoints),
                              on_event=on_event, watchdog=fakes.failure if fakes else None)
            t0 = time.monotonic()
            try:
                summary = station.run()
            finally:
                manifest["wall_seconds"] = round(time.monotonic() - t0, 3)
                manifest["packets"] = {"tlog": tlog.packets}
        manifest["status"] = "finished"
        manifest["summary"] = summary.as_dict()
        return run_dir, summary
    except KeyboardInterrupt:
        manifest["status"] = "interrupted"
        raise
    except FleetError as exc:
        manifest["status"] = "failed"
        manifest["error"] = str(exc)
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
        manifest["ended"] = datetime.now(UTC).isoformat()
        _write_manifest(manifest_path, _clean(manifest))
