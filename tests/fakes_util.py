"""Helpers for the fakes' tests: start `python -m fakes` as a real process, talk to it over UDP."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from pymavlink import mavutil

from fakes.ports import free_base_port

ROOT = Path(__file__).resolve().parents[1]
G = 9.80665


@contextmanager
def fakes(*args: str, vehicles: int = 1, speedup: float = 1.0, base_port: int | None = None):
    """Run `python -m fakes` with these extra args; yields (process, base_port).

    On exit it sends SIGTERM and checks the process ends with status 0.
    """
    base = base_port or free_base_port(vehicles)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "fakes", "--vehicles", str(vehicles), "--base-port", str(base),
           "--speedup", str(speedup), *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, cwd=ROOT)
    try:
        line = proc.stdout.readline()
        assert line.strip() == f"fakes: ready {vehicles} vehicles", (line, proc.stderr.read())
        yield proc, base
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            code = proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
        assert code == 0, proc.stderr.read()


class Client:
    """A ground station of one: pymavlink udpout to one vehicle port, system 255/190."""

    def __init__(self, port: int, target: int = 1):
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                               source_component=190)
        self.mav = self.conn.mav
        self.target = target
        self.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def close(self) -> None:
        self.conn.close()

    def recv(self, types=None, timeout: float = 10.0, cond=None):
        """The next message of these types (and satisfying cond), or None after timeout s."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(type=types, blocking=True, timeout=0.2)
            if msg is not None and (cond is None or cond(msg)):
                return msg
        return None

    def collect(self, types, sim_seconds: float, timeout: float = 60.0) -> list:
        """Messages of these types until time_boot_ms has advanced by sim_seconds."""
        out, start = [], None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(type=types, blocking=True, timeout=0.2)
            if msg is None:
                continue
            t = msg.time_boot_ms
            start = t if start is None else start
            if t - start > sim_seconds * 1000:
                return out
            out.append(msg)
        raise AssertionError(f"sim time did not advance {sim_seconds} s within {timeout} s")

    def command(self, command: int, *params: float, target: int | None = None,
                timeout: float = 5.0):
        """Send COMMAND_LONG (retried up to 3 times) and return its COMMAND_ACK."""
        p = list(params) + [0.0] * (7 - len(params))
        for _ in range(3):
            self.mav.command_long_send(target or self.target, 1, command, 0, *p)
            ack = self.recv("COMMAND_ACK", timeout=timeout / 3, cond=lambda m: m.command == command)
            if ack is not None:
                return ack
        raise AssertionError(f"no COMMAND_ACK for command {command}")

    def interval(self, msgid: int, hz: float) -> None:
        ack = self.command(mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msgid,
                           -1 if hz < 0 else 1e6 / hz)
        assert ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED

    def set_mode(self, mode: int) -> None:
        ack = self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE,
                           mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
        assert ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED

    def attitude_target(self, roll_rad: float, type_mask: int = 198, yaw_rate: float = 0.0):
        """SET_ATTITUDE_TARGET with q = quaternion(roll, 0, 0)."""
        q = [math.cos(roll_rad / 2), math.sin(roll_rad / 2), 0.0, 0.0]
        self.mav.set_attitude_target_send(0, self.target, 1, type_mask, q, 0.0, 0.0, yaw_rate,
                                          0.5)


class Repeater:
    """Calls fn every period wall seconds in a thread until stopped (a station's 5 Hz loop)."""

    def __init__(self, fn, period: float):
        self.fn, self.period = fn, period
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            self.fn()
            self._stop.wait(self.period)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self.stop()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)


def unwrapped_yaw_rate(samples) -> float:
    """Least-squares slope (rad/s) of unwrapped ATTITUDE yaw against time_boot_ms."""
    ts, ys, prev, offset = [], [], None, 0.0
    for m in samples:
        if prev is not None:
            d = m.yaw - prev
            offset -= 2 * math.pi * round(d / (2 * math.pi))
        prev = m.yaw
        ts.append(m.time_boot_ms / 1000.0)
        ys.append(m.yaw + offset)
    n = len(ts)
    mt, my = sum(ts) / n, sum(ys) / n
    return sum((t - mt) * (y - my) for t, y in zip(ts, ys, strict=True)) / sum(
        (t - mt) ** 2 for t in ts)
