"""Start and stop the fake autopilot (`python -m fakes`) as a subprocess for a mission.

The station never imports `fakes`: it talks to the fakes over UDP exactly as it would talk to
ArduPlane SITL, so this module only builds a command line and watches a process.
"""

from __future__ import annotations

import contextlib
import json
import os
import selectors
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from fleet.errors import LinkError
from fleet.mission.layers import FakesConfig


@dataclass(frozen=True)
class FakeLaunch:
    """How the fakes are started: argv, the endpoints the station connects to, and where the
    fakes' own log goes."""

    argv: tuple[str, ...]
    endpoints: tuple[str, ...]
    log_path: Path


def fake_launch(config: FakesConfig, folder: Path) -> FakeLaunch:
    """How to start the fakes of `config`, their log (and the field they sense, as
    `field.json`) in `folder`."""
    argv = [sys.executable, "-m", "fakes", *config.args]
    if config.field is not None:
        field_file = folder / "field.json"
        field_file.write_text(json.dumps(config.field) + "\n")
        argv += ["--field", f"@{field_file}"]
    return FakeLaunch(tuple(argv), config.endpoints, folder / "fakes.log")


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
