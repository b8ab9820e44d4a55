"""Start and stop the fake autopilot (`python -m fakes`) as a subprocess for a mission.

The station never imports `fakes`: it talks to the fakes over UDP exactly as it would talk to
ArduPlane SITL, so this module only builds a command line and watches a process.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import selectors
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fleet.errors import LinkError
from fleet.mission.spec import Mission


@dataclass(frozen=True)
class FakeLaunch:
    """How the fakes are started: argv, the endpoints the station connects to, and where the
    fakes' own log goes."""

    argv: tuple[str, ...]
    endpoints: tuple[str, ...]
    log_path: Path


def fake_launch(
    mission: Mission,
    positions: np.ndarray,
    headings: np.ndarray,
    log_path: Path,
    base_port: int | None = None,
) -> FakeLaunch:
    """The fakes' command line for `mission`.

    positions (N, 2) metres ENU around home; headings (N,) radians CCW from East. Vehicle i is
    system id i + 1 at altitude layer altitude + i * altitude_step.
    """
    v, c = mission.vehicles, mission.control
    port = v.base_port if base_port is None else base_port
    n = len(positions)
    argv = [
        sys.executable, "-m", "fakes",
        "--vehicles", str(n), "--base-port", str(port),
        "--speedup", f"{v.speedup:g}", "--seed", str(mission.swarm.seed),
        # "=" keeps argparse from reading a leading minus sign as an option.
        "--home=" + ",".join(f"{x:.9g}" for x in v.home),
        "--airspeed", f"{c.speed:g}", "--roll-limit", f"{v.roll_limit_deg:g}",
        "--roll-tau", f"{v.roll_tau:g}", f"--wind={v.wind[0]:g},{v.wind[1]:g}",
        "--profile", c.profile,
    ]
    for i, ((east, north), alpha) in enumerate(zip(positions, headings, strict=True)):
        compass = math.degrees(math.pi / 2 - alpha) % 360.0
        alt = v.altitude + i * v.altitude_step
        argv.append(f"--start={east:.3f},{north:.3f},{alt:.1f},{compass:.2f}")
    if mission.sensor.source == "vehicle":
        argv += ["--field", json.dumps(_resolved_field(mission))]
        if mission.sensor.noise_std > 0:
            argv += ["--field-noise", f"{mission.sensor.noise_std:g}"]
    for fault in v.faults:
        back = "never" if math.isinf(fault.back_at) else f"{fault.back_at:g}"
        argv += ["--fault", f"{fault.vehicle}:{fault.silent_at:g}:{back}"]
    for reject in v.rejects:
        argv += ["--reject", f"{reject.vehicle}:{reject.command}:{reject.count}"]
    if v.on_ground:
        argv.append("--on-ground")
    endpoints = tuple(f"udpout:127.0.0.1:{port + 10 * i}" for i in range(n))
    return FakeLaunch(tuple(argv), endpoints, log_path)


def _resolved_field(mission: Mission) -> dict:
    spec = dict(mission.field)
    if spec.get("kind") == "grid" and mission.path is not None:
        spec["path"] = str((mission.path.parent / spec["path"]).resolve())
    return spec


class FakeFleet:
    """The fakes' process: started on enter (waiting for its ready line), stopped on exit."""

    def __init__(self, launch: FakeLaunch, ready_timeout: float = 20.0):
        self.launch = launch
        self.ready_timeout = ready_timeout
        self.process: subprocess.Popen | None = None
        self._log = None

    def __enter__(self) -> FakeFleet:
        self._log = open(self.launch.log_path, "wb")  # noqa: SIM115 - closed in stop()
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
        self.process = subprocess.Popen(
            self.launch.argv, stdout=subprocess.PIPE, stderr=self._log, env=env,
            start_new_session=True,
        )
        try:
            self._wait_ready()
        except BaseException:
            self.stop()
            raise
        return self

    def _wait_ready(self) -> None:
        assert self.process is not None and self.process.stdout is not None
        deadline = time.monotonic() + self.ready_timeout
        sel = selectors.DefaultSelector()
        sel.register(self.process.stdout, selectors.EVENT_READ)
        buffer = b""
        try:
            while time.monotonic() < deadline:
                if self.process.poll() is not None:
                    break
                if sel.select(timeout=0.1):
                    chunk = os.read(self.process.stdout.fileno(), 4096)
                    if not chunk:
                        break
                    buffer += chunk
                    if b"fakes: ready" in buffer:
                        self._drain_stdout()
                        return
        finally:
            sel.close()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.process.wait(timeout=1.0)
        raise LinkError(f"the fake autopilots did not start (exit {self.process.poll()}): "
                        f"{self._last_log_line()} (see {self.launch.log_path})")

    def _drain_stdout(self) -> None:
        """Copy whatever the fakes print after their ready line into their log, so a full pipe
        can never block them."""
        out, log = self.process.stdout, self._log

        def copy() -> None:
            with contextlib.suppress(ValueError, OSError):  # closed by stop(): done
                for line in iter(out.readline, b""):
                    log.write(line)

        threading.Thread(target=copy, name="fakes-stdout", daemon=True).start()

    def _last_log_line(self) -> str:
        self._log.flush()
        lines = self.launch.log_path.read_text(errors="replace").strip().splitlines()
        return lines[-1] if lines else "(nothing logged)"

    def failure(self) -> str | None:
        """None while the fakes run; once they have died, a line saying how."""
        if self.process is None or self.process.poll() is None:
            return None
        return (f"the fake autopilots stopped (exit {self.process.returncode}): "
                f"{self._last_log_line()} (see {self.launch.log_path})")

    def stop(self) -> None:
        """SIGTERM, then SIGKILL after 5 s; idempotent."""
        proc = self.process
        if proc is not None and proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if proc is not None and proc.stdout is not None:
            proc.stdout.close()
        if self._log is not None:
            self._log.close()
            self._log = None

    def __exit__(self, *exc) -> None:
        self.stop()
