"""A swarm over several MAVLink networks, flown end to end: fakes split into networks that reuse
the same system ids, one fleet id each in every output."""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest
from e2e_util import MISSIONS, fleet_run, mission_copy
from fakes_util import free_base_port
from pymavlink import mavutil

from fleet.errors import MissionError
from fleet.mission.check import load_mission, parse_mission
from fleet.record import blueprint as bp
from fleet.record.rrd import RrdRecording

pytestmark = pytest.mark.e2e
SPLIT_RUN = [pytest.mark.slow, pytest.mark.xdist_group("split-run")]  # one flight, ~40 s


def test_a_thousand_fakes_are_a_mission_not_a_refusal():
    text = (MISSIONS / "gaussian-5.toml").read_text().replace("count = 5", "count = 1000")
    mission = parse_mission(text)  # was: "expected vehicles (MAVLink system ids 1..254)"
    assert mission.swarm.count == 1000


def test_more_aircraft_than_one_network_of_endpoints_holds_is_refused_naming_the_key():
    text = (MISSIONS / "gaussian-5.toml").read_text().replace("count = 5", "count = 300")
    text = text.replace('kind = "fake"', 'kind = "endpoints"\nendpoints = ["udpin:0.0.0.0:14550"]')
    with pytest.raises(MissionError, match=r"\[swarm\] count: at most 254 vehicles on one "
                                           r"MAVLink network"):
        parse_mission(text)


@pytest.fixture(scope="module")
def split_run(tmp_path_factory):
    """gaussian-5 with six aircraft on two networks of three: system ids 1..3 on each."""
    tmp = tmp_path_factory.mktemp("networks")
    mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp / "split.toml",
                           swarm={"count": 6}, vehicles={"network_size": 3})
    assert load_mission(mission).vehicles.network_size == 3
    run = fleet_run(mission, tmp / "runs", "--base-port", str(free_base_port(6)))
    assert run.returncode == 0, run.stdout + run.stderr
    return run


@SPLIT_RUN[0]
@SPLIT_RUN[1]
def test_two_networks_holding_the_same_system_ids_are_six_aircraft(split_run):
    summary = split_run.manifest["summary"]
    assert summary["vehicles"] == [1, 2, 3, 4, 5, 6]
    assert sorted(summary["final"]) == ["1", "2", "3", "4", "5", "6"]
    nets = split_run.manifest["networks"]
    assert [(n["name"], n["id_offset"], n["tlog"]) for n in nets] == [
        ("net1", 0, "session-net1.tlog"), ("net2", 3, "session-net2.tlog")]
    for n in nets:
        conn = mavutil.mavlink_connection(str(split_run.folder / n["tlog"]))
        sources = Counter()
        while (msg := conn.recv_match()) is not None:
            sources[msg.get_srcSystem()] += 1
        # Each network's own log, as MAVProxy would read it: system ids 1..3 and the station.
        assert set(sources) == {1, 2, 3, 255}, (n["name"], sources)
    assert "6 vehicles [1, 2, 3, 4, 5, 6]" in split_run.stdout


@SPLIT_RUN[0]
@SPLIT_RUN[1]
def test_the_recording_names_six_aircraft(split_run):
    rec = RrdRecording(split_run.folder / "session.rrd")
    _, ids = rec.class_ids()
    assert sorted(set().union(*map(set, ids))) == [1, 2, 3, 4, 5, 6]
    _, texts, _ = rec.text_log()
    for fid in range(1, 7):
        assert any(f"vehicle {fid} joined" in t for t in texts)
    assert bp.VEHICLES in rec.entities
    json.dumps(split_run.manifest)  # run.json stays plain JSON


@SPLIT_RUN[0]
@SPLIT_RUN[1]
def test_the_run_folder_replays_as_one_swarm_of_six(split_run, tmp_path):
    from replay_util import replay, ticks

    out = tmp_path / "replay.rrd"
    proc = replay(split_run.folder, out)
    assert proc.returncode == 0, proc.stderr
    assert "6 vehicles (v1, v2, v3, v4, v5, v6)" in proc.stdout
    assert "recomputed with mission gaussian-5" in proc.stdout
    rec = RrdRecording(out)
    recorded = ticks(rec, f"{bp.COMMANDED}/recorded")
    assert sorted(recorded.slots) == [1, 2, 3, 4, 5, 6]
    # One burst per tick across both networks: the same ticks as the live run flew.
    assert len(recorded.times) > 0.9 * split_run.manifest["summary"]["ticks"]
    recomputed = ticks(rec, f"{bp.COMMANDED}/recomputed").omega
    np.testing.assert_allclose(recomputed, recorded.omega, atol=1e-6)


NETWORKED = '''
name = "two-swarms"
[field]
kind = "gaussian"
centre = [800.0, 600.0]
std = 400.0
[swarm]
count = 6
[run]
duration = 240.0
epsilon = 100.0
hold = 15.0
[vehicles]
kind = "endpoints"
speedup = 10.0
wait = 10.0
'''


def networks_toml(*nets: tuple[str, int, list[str]]) -> str:
    return "".join(f'[[vehicles.networks]]\nname = "{name}"\nid_offset = {offset}\n'
                   f"endpoints = {endpoints!r}\n".replace("'", '"')
                   for name, offset, endpoints in nets)


@pytest.mark.parametrize("nets, match", [
    ([("a", 0, ["udpin:0.0.0.0:14550"]), ("b", 100, ["udpin:0.0.0.0:14560"])],
     r"networks 'a' \(id_offset 0\) and 'b' \(id_offset 100\) would share fleet ids"),
    ([("a", 0, ["udpin:0.0.0.0:14550"]), ("b", 300, ["udpin:0.0.0.0:14550"])],
     r"networks\[1\] endpoints\[0\]: 'udpin:0.0.0.0:14550' is already an endpoint of network"),
    ([("a", 0, ["udpin:0.0.0.0:14550"]), ("a", 300, ["udpin:0.0.0.0:14560"])],
     r"network name 'a' is given twice"),
    ([("a b", 0, ["udpin:0.0.0.0:14550"])], r"networks\[0\] name: expected letters"),
])
def test_networks_that_could_mix_their_aircraft_are_refused_naming_the_key(nets, match):
    with pytest.raises(MissionError, match=match):
        parse_mission(NETWORKED + networks_toml(*nets))


def test_three_hundred_aircraft_on_two_networks_are_a_mission_of_endpoints():
    m = parse_mission(NETWORKED.replace("count = 6", "count = 300") + networks_toml(
        ("north", 0, ["udpin:0.0.0.0:14550"]), ("south", 255, ["udpin:0.0.0.0:14560"])))
    assert [(n.name, n.id_offset) for n in m.vehicles.networks] == [("north", 0), ("south", 255)]


@pytest.mark.slow
def test_two_sitl_style_swarms_on_their_own_networks_fly_as_one(tmp_path):
    """Two fakes processes, each a SITL-like swarm with system ids 1..3, named as two networks
    with offsets 0 and 255: six aircraft, fleet ids 1..3 and 256..258."""
    from fakes_util import fakes

    with fakes(vehicles=3, speedup=10.0) as (_, a), fakes(vehicles=3, speedup=10.0) as (_, b):
        mission = tmp_path / "two.toml"
        mission.write_text(NETWORKED + networks_toml(
            ("north", 0, [f"udpout:127.0.0.1:{a + 10 * i}" for i in range(3)]),
            ("south", 255, [f"udpout:127.0.0.1:{b + 10 * i}" for i in range(3)])))
        run = fleet_run(mission, tmp_path / "runs")
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.manifest["summary"]["vehicles"] == [1, 2, 3, 256, 257, 258]
    logs = {n["name"]: n["tlog"] for n in run.manifest["networks"]}
    assert logs == {"north": "session-north.tlog", "south": "session-south.tlog"}
    assert "6 vehicles [1, 2, 3, 256, 257, 258]" in run.stdout
