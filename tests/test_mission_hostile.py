"""Mission files that once gave tracebacks or flew the fakes into a crash: each is now one line
naming the file and the key, exit 2, before any run folder is made; random and mutated files
never get past the checker with a value the station or the fakes cannot fly."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fakes import __main__ as fakes_cli
from fakes import telemetry as T
from fakes.server import Server
from fleet.errors import MissionError
from fleet.mission import layers
from fleet.mission.check import parse_mission

ROOT = Path(__file__).resolve().parents[1]
BASE = (ROOT / "missions" / "gaussian-5.toml").read_text()
ENDPOINTS = '''
[vehicles]
kind = "endpoints"
endpoints = ["udpout:127.0.0.1:14560", "udpout:127.0.0.1:14570", {third}]
'''


def endpoints_mission(third: str) -> str:
    base = BASE[:BASE.index("[vehicles]")] + BASE[BASE.index("[sensor]"):]
    return base + ENDPOINTS.format(third=third)


@pytest.mark.parametrize(("text", "message"), [
    (BASE.replace("duration = 240.0", "duration = 1e300"), r"\[run\] duration: expected"),
    (BASE.replace("altitude_step = 10.0", "altitude_step = 1e7"),
     r"\[vehicles\] altitude_step: expected metres between layers"),
    (BASE.replace("radius = 80.0", "radius = 1e12"), r"\[swarm\] radius: expected metres"),
    (BASE.replace("speedup = 10.0", "speedup = 10.0\nwind = [1e6, 0]"),
     r"\[vehicles\] wind: expected m/s in \[-50, 50\]"),
    (endpoints_mission('"udpout:127.0.0.1:99999"'),
     r"\[vehicles\] endpoints\[2\]: endpoint 'udpout:127.0.0.1:99999': port 99999 is not in"),
    (endpoints_mission('"udp:127.0.0.1:14580"'), r"endpoints\[2\]: .*unknown kind 'udp'"),
    (endpoints_mission('"udpout:127.0.0.1"'), r"endpoints\[2\]: .*expected udpout:HOST:PORT"),
    (endpoints_mission('"udpout:127.0.0.1:14560"'),
     r"endpoints\[2\]: 'udpout:127.0.0.1:14560' is the same endpoint as \[vehicles\] "
     r"endpoints\[0\]"),
])
def test_values_nobody_can_fly_are_named_at_load(text, message):
    with pytest.raises(MissionError, match=message):
        parse_mission(text, Path("m.toml"))


@pytest.mark.parametrize(("values", "message"), [
    (np.zeros(0), "grid must be 2-D"),
    (np.ones((4, 4)) * (1 + 2j), "a grid must hold real numbers"),
    (np.array([["a", "b"], ["c", "d"]]), "a grid must hold real numbers"),
])
def test_grids_must_be_real_two_dimensional_arrays(tmp_path, values, message):
    np.save(tmp_path / "g.npy", values)
    (tmp_path / "empty.npy").write_bytes(b"")
    text = BASE.replace('kind = "gaussian"\npeak = 1.0\ncentre = [800.0, 600.0]\nstd = 400.0',
                        'kind = "grid"\npath = "g.npy"\nextent = [0, 10, 0, 10]\nfill = 0.0')
    with pytest.raises(MissionError, match=message):
        parse_mission(text, tmp_path / "m.toml")
    with pytest.raises(MissionError, match="cannot read grid"):
        parse_mission(text.replace("g.npy", "empty.npy"), tmp_path / "m.toml")


def test_a_bad_endpoint_exits_2_before_any_run_folder_is_made(tmp_path):
    mission = tmp_path / "bad.toml"
    mission.write_text(endpoints_mission('"udpout:127.0.0.1:99999"'))
    proc = subprocess.run([sys.executable, "-m", "fleet.cli", "run", str(mission), "--out",
                           str(tmp_path / "runs")], capture_output=True, text=True, cwd=ROOT,
                          timeout=60)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "endpoints[2]" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "runs").exists()


def flyable(mission) -> None:
    """Build everything a run builds from `mission` without sockets: each layer's config, and
    for fakes their command line, their server and one physics step with every message they
    stream packed (the struct packing is where impossible values used to crash them)."""
    layers.controller(mission), layers.sensor(mission), layers.recorder_config(mission)
    layers.turn_config(mission), layers.link_config(mission)
    if mission.vehicles.kind != "fake":
        return
    fc = layers.fakes_config(mission)
    # Past one network's size the fakes are a process per network: each builds its own.
    networks = len(layers.networks(mission, list(fc.endpoints)))
    for k in range(networks):
        extra = ["--network", str(k)] if networks > 1 else []
        args = fakes_cli.parser().parse_args([*fc.args, *extra])
        server = Server(fakes_cli.config(args))
        server.fleet.step(0.01)
        snap = T.Snapshot(server.fleet, server.home)
        for i in range(server.fleet.n):
            for msgid in T.DEFAULT_INTERVAL_S:
                T.build(msgid, server.vehicles[i].mav, i, snap, server).pack(
                    server.vehicles[i].mav)


KEYS = ["duration", "epsilon", "hold", "radius", "count", "speed", "k_gamma", "rate_hz",
        "speedup", "altitude", "altitude_step", "roll_limit_deg", "wait", "seed"]
NUMBERS = st.one_of(st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0, -1, 1e300, 1e-300, 2**31, 2**63, 65535, 65536]))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(KEYS), NUMBERS), min_size=1, max_size=4),
       st.binary(max_size=8), st.integers(0, len(BASE)))
def test_random_and_mutated_missions_fail_in_one_line_or_fly(changes, noise, cut):
    text = BASE
    for key, value in changes:
        rendered = repr(value) if not isinstance(value, float) else (
            "nan" if value != value else "inf" if value == float("inf") else
            "-inf" if value == float("-inf") else repr(value))
        text = "\n".join(f"{key} = {rendered}" if line.split(" = ")[0] == key else line
                         for line in text.splitlines())
    if noise:
        text = text[:cut] + noise.decode("latin-1") + text[cut:]
    try:
        mission = parse_mission(text, Path("fuzz.toml"))
    except MissionError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("fuzz.toml: ")
        return
    flyable(mission)
