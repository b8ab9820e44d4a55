"""Helpers for the replay tests: run `fleet replay`, line up a live recording with its replay,
start and stop `fleet run` by hand (for Ctrl-C and SIGKILL), write a tlog with pymavlink."""

from __future__ import annotations

import contextlib
import os
import signal
import struct
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from e2e_util import ROOT, fleet
from fakes_util import Client
from pymavlink import mavutil

from fleet.playback.reader import TlogReader
from fleet.record import blueprint as bp
from fleet.record.rrd import RrdRecording


def replay(tlog: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    """`fleet replay TLOG --out OUT ...` in a subprocess."""
    return fleet("replay", str(tlog), "--out", str(out), *extra, cwd=out.parent, timeout=120)


@dataclass
class Ticks:
    """The control ticks of a recording that commanded vehicles, in order.

    times: (T,) s vehicle time; ids: T arrays (N_t,); positions: T arrays (N_t, 2) metres ENU;
    omega: (T, K) rad/s per series slot, NaN where absent; slots: (K,) system ids of the slots.
    """

    times: np.ndarray
    ids: list[np.ndarray]
    positions: list[np.ndarray]
    omega: np.ndarray
    slots: np.ndarray


def ticks(rec: RrdRecording, omega_entity: str = bp.OMEGA) -> Ticks:
    """Ticks of `rec` with at least one vehicle (a tick with none sends no command burst)."""
    times, ids = rec.class_ids()
    _, positions = rec.points()
    t_om, slots, omega = rec.vehicle_series(omega_entity)
    assert np.array_equal(t_om, times)
    keep = [k for k, i in enumerate(ids) if len(i)]
    return Ticks(times[keep], [ids[k] for k in keep], [positions[k] for k in keep],
                 omega[keep], slots)


def popen_run(mission: Path, out: Path, base_port: int) -> subprocess.Popen:
    """Start `fleet run` without waiting (stdout/stderr to files in out's parent)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    logs = out.parent
    return subprocess.Popen(
        [sys.executable, "-m", "fleet.cli", "run", str(mission), "--out", str(out),
         "--base-port", str(base_port), "--quiet"],
        cwd=logs, env=env, stdout=open(logs / "run.out", "wb"),  # noqa: SIM115
        stderr=open(logs / "run.err", "wb"),  # noqa: SIM115
    )


def wait_for_commands(out: Path, commands: int, proc: subprocess.Popen,
                      timeout: float = 60.0) -> Path:
    """Poll the run folder until its tlog holds `commands` SET_ATTITUDE_TARGET packets (one
    per vehicle and tick); returns the run folder."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, (out.parent / "run.err").read_text()
        folders = sorted(out.glob("*/session.tlog"))
        if folders and folders[0].stat().st_size > 0:
            n = sum(m.get_type() == "SET_ATTITUDE_TARGET" for _, m in TlogReader(folders[0]))
            if n >= commands:
                return folders[0].parent
        time.sleep(0.3)
    raise AssertionError(f"fewer than {commands} turn commands within {timeout} s")


def children(pid: int) -> list[int]:
    """Process ids of the direct children of `pid` (Linux /proc)."""
    out: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError):
            out += [int(c) for c in (task / "children").read_text().split()]
    return out


def stop_orphans(pids: list[int]) -> None:
    """SIGTERM processes left behind by a killed parent (by their ids), then reap them."""
    for pid in pids:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + 10
    for pid in pids:
        while time.monotonic() < deadline and Path(f"/proc/{pid}").exists():
            stat = Path(f"/proc/{pid}/stat").read_text() if Path(f"/proc/{pid}").exists() else ""
            if ") Z " in stat:
                break
            time.sleep(0.05)


def record_with_pymavlink(path: Path, base_port: int, vehicles: int, sim_seconds: float) -> None:
    """A tlog written with pymavlink alone, as MAVProxy writes one: a `mavlogfile` opened for
    writing gets `>Q` microseconds (pymavlink's `usec & ~3`) + `get_msgbuf()` of every message
    received, from one udpout connection per fake vehicle with streams requested at 10 Hz.
    (pymavlink's `setup_logfile` does this in `mavfile.recv_msg`, which its UDP class overrides
    without logging, so the records are written here the same way.)"""
    clients = [Client(base_port + 10 * i, target=i + 1) for i in range(vehicles)]
    log = mavutil.mavlogfile(str(path), write=True)
    try:
        for c in clients:
            c.interval(mavutil.mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10)
            c.interval(mavutil.mavlink.MAVLINK_MSG_ID_ATTITUDE, 10)
        start: dict[int, int] = {}
        done: set[int] = set()
        deadline = time.monotonic() + 60
        while len(done) < vehicles and time.monotonic() < deadline:
            for k, c in enumerate(clients):
                msg = c.conn.recv_match(blocking=True, timeout=0.02)
                if msg is None or msg.get_type() == "BAD_DATA":
                    continue
                usec = int(msg._timestamp * 1e6) & ~3
                log.write(struct.pack(">Q", usec) + msg.get_msgbuf())
                if msg.get_type() == "GLOBAL_POSITION_INT":
                    start.setdefault(k, msg.time_boot_ms)
                    if msg.time_boot_ms - start[k] > sim_seconds * 1000:
                        done.add(k)
        assert len(done) == vehicles, "the fakes did not stream positions"
    finally:
        for c in clients:
            c.close()
        log.close()


def assert_recomputes_the_commands(folder: Path, mission: Path, out: Path) -> RrdRecording:
    """Replay the run in `folder` with `mission` into `out` (an .rrd) and check that the
    recomputed commands are the recorded ones (atol 1e-6 rad/s) over more than 100 samples;
    returns the replay's recording."""
    proc = replay(folder / "session.tlog", out, "--mission", str(mission))
    assert proc.returncode == 0, proc.stderr
    rec = RrdRecording(out)
    recorded = ticks(rec, f"{bp.COMMANDED}/recorded").omega
    recomputed = ticks(rec, f"{bp.COMMANDED}/recomputed").omega
    assert recorded.shape == recomputed.shape and np.isfinite(recorded).sum() > 100
    np.testing.assert_allclose(recomputed, recorded, atol=1e-6)
    return rec
