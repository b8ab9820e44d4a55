"""Helpers for end-to-end tests: run `fleet run` as a real process, read what it wrote."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink import mavutil

from fleet.link.geo import LocalFrame

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"
# Where fakes started apart from the station begin: (east, north) metres, 100 m up, heading 45.
STARTS = ((0, 0), (60, 10), (-30, 50), (20, -60), (-50, -20))


@dataclass
class Run:
    returncode: int
    stdout: str
    stderr: str
    folder: Path | None

    @property
    def manifest(self) -> dict:
        return json.loads((self.folder / "run.json").read_text())


def fleet(*args: str, cwd: Path, timeout: float = 240.0) -> subprocess.CompletedProcess:
    """Run the `fleet` CLI in a subprocess (the installed package or this checkout)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "fleet.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def fleet_run(mission: Path, out: Path, *extra: str, timeout: float = 240.0) -> Run:
    """`fleet run MISSION --out OUT ...`; finds the run folder it created."""
    proc = fleet("run", str(mission), "--out", str(out), *extra, cwd=out.parent, timeout=timeout)
    folders = sorted(p for p in out.glob("*") if p.is_dir()) if out.exists() else []
    return Run(proc.returncode, proc.stdout, proc.stderr, folders[-1] if folders else None)


def fleet_run_watching(mission: Path, out: Path, cue, on_cue, timeout: float = 240.0) -> Run:
    """`fleet run MISSION --out OUT`, calling `on_cue()` once as soon as `cue(lines)` holds for
    the stderr lines so far (at once when `cue` is None)."""
    import threading

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "fleet.cli", "run", str(mission), "--out",
                             str(out)], cwd=out.parent, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    lines: list[str] = []

    def read_stderr() -> None:
        cued = False
        for line in proc.stderr:
            lines.append(line)
            if not cued and cue is not None and cue(lines):
                cued = True
                on_cue()

    if cue is None:
        on_cue()
    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    try:
        stdout = proc.stdout.read()
        proc.wait(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(timeout=5)
    folders = sorted(p for p in out.glob("*") if p.is_dir()) if out.exists() else []
    return Run(proc.returncode, stdout, "".join(lines), folders[-1] if folders else None)


def fly_against_fakes(tmp_path: Path, name: str, *fake_args: str, aircraft: int = 5,
                      speedup: float = 10.0, silent: int = 0,
                      **sections: dict) -> tuple[Run, Path]:
    """Start `aircraft` fakes apart from the station (at STARTS, with `fake_args`), fly a copy
    of the default mission against their endpoints and `silent` more where nobody answers
    (sections override its keys), stop the fakes. Returns the run and the mission file, as
    SITL or real aircraft would be flown."""
    from fakes_util import fakes, free_base_port

    starts = [f"--start={e},{n},100,45" for e, n in STARTS[:aircraft]]
    with fakes(*starts, *fake_args, vehicles=aircraft, speedup=speedup) as (_, base):
        endpoints = [f"udpout:127.0.0.1:{base + 10 * i}" for i in range(aircraft)]
        quiet = free_base_port(silent) if silent else 0
        endpoints += [f"udpout:127.0.0.1:{quiet + 10 * i}" for i in range(silent)]
        vehicles_section = {"kind": "endpoints", "endpoints": endpoints, "speedup": speedup,
                            "wait": 10.0, **sections.pop("vehicles", {})}
        swarm = {"count": aircraft + silent, **sections.pop("swarm", {})}
        mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / f"{name}.toml",
                               swarm=swarm, vehicles=vehicles_section, **sections)
        return fleet_run(mission, tmp_path / "runs"), mission


def mission_copy(src: Path, dst: Path, **sections: dict) -> Path:
    """Copy a mission file, appending or overriding keys per section (simple TOML rewrite)."""
    import tomllib

    data = tomllib.loads(src.read_text())
    for section, values in sections.items():
        data.setdefault(section, {}).update(values)
    dst.write_text(_toml(data))
    return dst


def _toml(data: dict) -> str:
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + "}"
        if isinstance(v, list | tuple):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    top = [f"{k} = {value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    tables = [f"[{k}]\n" + "\n".join(f"{kk} = {value(vv)}" for kk, vv in v.items())
              for k, v in data.items() if isinstance(v, dict)]
    return "\n".join(top) + "\n\n" + "\n\n".join(tables) + "\n"


def tlog_tracks(path: Path, home: tuple[float, float]) -> dict[int, np.ndarray]:
    """GLOBAL_POSITION_INT of every vehicle in a tlog, as (T, 2) metres ENU around home."""
    frame = LocalFrame(*home)
    conn = mavutil.mavlink_connection(str(path))
    tracks: dict[int, list] = {}
    while (msg := conn.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        tracks.setdefault(msg.get_srcSystem(), []).append((msg.lat * 1e-7, msg.lon * 1e-7))
    out = {}
    for sysid, rows in tracks.items():
        lat, lon = np.array(rows).T
        out[sysid] = np.stack(frame.to_enu(lat, lon), axis=-1)
    return out
