"""What every test shares: under pytest-xdist each worker process looks for free UDP ports in
its own range, so two tests running side by side cannot both pick a port that is free when they
check and bind it a moment later (the fakes bind it from their own process, after a second of
start-up); and the station's state folder (signing timestamps) is a temporary one per worker,
never the user's, which parallel runs would share.

The ranges lie below Linux's ephemeral ports (32768-60999), so a socket bound to port 0
anywhere on the machine (every station's udpout link, every client) cannot take a chosen port
either. Child processes (`fleet run`, `fleet sweep` and its Dask workers) inherit both through
the environment.
"""

from __future__ import annotations

import os

import pytest

from fakes.ports import RANGE_VARIABLE

# [low, high), split evenly among the workers. Every base port found is low + 10 k, so ours end
# in 3: fakes and SITL elsewhere on the machine (the fakes' default range, SITL's 14550 + 10 i)
# sit on multiples of ten, and a fleet of 1000 of them fills every one from 20000 to 29990.
PORTS = (20003, 32763)


def worker_ports(worker: str, workers: int) -> tuple[int, int]:
    """[low, high) of the UDP ports of xdist worker `worker` ("gw0", "gw1", ...) of `workers`;
    a replacement for a crashed worker (numbered on from `workers`) takes over a slot's range."""
    index = int(worker.removeprefix("gw")) % workers
    width = (PORTS[1] - PORTS[0]) // workers // 10 * 10
    return PORTS[0] + index * width, PORTS[0] + (index + 1) * width


_low, _high = worker_ports(os.environ.get("PYTEST_XDIST_WORKER", "gw0"),
                           int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
os.environ[RANGE_VARIABLE] = f"{_low}-{_high}"


@pytest.fixture(autouse=True, scope="session")
def _own_state_folder(tmp_path_factory):
    """$XDG_STATE_HOME in a temporary folder for the whole session (tests that need a state
    folder of their own still set one with monkeypatch)."""
    saved = os.environ.get("XDG_STATE_HOME")
    os.environ["XDG_STATE_HOME"] = str(tmp_path_factory.mktemp("state"))
    yield
    if saved is None:
        os.environ.pop("XDG_STATE_HOME", None)
    else:
        os.environ["XDG_STATE_HOME"] = saved


@pytest.fixture(scope="session")
def default_run(tmp_path_factory):
    """One real `fleet run` of the default mission (missions/gaussian-5.toml, fakes at 10x),
    flown once for every test that reads it (mark them xdist_group("default-run"), so that
    under xdist they share the worker that flies it)."""
    from e2e_util import MISSIONS, fleet_run
    from fakes_util import free_base_port

    out = tmp_path_factory.mktemp("default") / "runs"
    run = fleet_run(MISSIONS / "gaussian-5.toml", out, "--base-port", str(free_base_port(5)))
    assert run.returncode == 0, run.stdout + run.stderr
    return run
