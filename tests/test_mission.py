"""Mission files: valid ones load into dataclasses; every fault is one line naming file and key."""

import math
from pathlib import Path

import pytest

from fleet.errors import MissionError
from fleet.mission.check import load_mission, parse_mission

GOOD = """
name = "demo"
[field]
kind = "gaussian"
std = 500.0
centre = [1000.0, 200.0]
[swarm]
count = 5
layout = "circle"
radius = 60.0
[control]
k_gamma = 0.5
speed = 15
[run]
duration = 200
epsilon = 50
hold = 10
[vehicles]
speedup = 20
faults = [{vehicle = 2, silent_at = 30, back_at = 60}, {vehicle = 3, silent_at = 40}]
[sensor]
source = "vehicle"
noise_std = 0.01
"""


def test_valid_mission_loads(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(GOOD)
    m = load_mission(path)
    assert m.name == "demo" and m.swarm.layout == "circle" and m.control.speed == 15.0
    assert m.vehicles.faults[0].back_at == 60.0 and math.isinf(m.vehicles.faults[1].back_at)
    assert m.sensor.source == "vehicle"
    assert m.field_model.source.tolist() == [1000.0, 200.0]
    assert m.text == GOOD


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("[swarm]", "[swarm]\ncolour = 1"), r"\[swarm\] colour: unknown key"),
        (("k_gamma = 0.5", 'k_gamma = "fast"'), r"\[control\] k_gamma: expected a number"),
        (("speed = 15", "speed = -15"),
         r"\[control\] speed: expected an airspeed in m/s in \[0.001, 200\], got -15.0"),
        (("count = 5", "count = 2"), r"\[swarm\] count: the swarm needs at least 3"),
        (("count = 5", "count = 5.5"), r"\[swarm\] count: expected an integer"),
        (("layout = \"circle\"", "layout = \"blob\""), r"layout: expected one of"),
        (("std = 500.0", "std = -1.0"), r"std must be positive"),
        (("vehicle = 2,", "vehicle = 9,"), r"vehicle 9 does not exist"),
        (("back_at = 60", "back_at = 10"), r"back_at: must be after silent_at"),
        (('kind = "gaussian"', 'kind = "grid"\npath = "nope.npy"\nextent = [0, 1, 0, 1]'),
         r"\[field\]"),
        (("[run]", "[runn]"), r"runn: unknown key"),
        (("duration = 200", "duration = [1]"), r"duration: expected a number"),
        (("count = 5", "count = 1001"),
         r"\[swarm\] count: expected vehicles \(fakes over several MAVLink networks\) in "
         r"\[1, 1000\]"),
        (("speedup = 20", "speedup = 20\nroll_limit_deg = 120"),
         r"roll_limit_deg: expected a bank limit in degrees in \[1, 89\]"),
        (("speedup = 20", "speedup = 20\nhome = [200.0, 500.0, 0.0]"),
         r"\[vehicles\] home: expected \[lat, lon, alt\]"),
        (("speedup = 20", "speedup = 20\naltitude = -50"), r"altitude: expected metres"),
        (("k_gamma = 0.5", "k_gamma = 0.5\nrate_hz = 1e-9"), r"rate_hz: expected control ticks"),
        (("[swarm]", "[swarm]\nseed = -1"),
         r"\[swarm\] seed: expected a seed in \[0, 4294967295\], got -1"),
        (("std = 500.0", "std = 500.0\npeak = nan"), r"peak must be a positive number"),
        (("{vehicle = 3, silent_at = 40}", "{vehicle = 3, silent_at = 40}]\n"
          "rejects = [{vehicle = 7, command = \"DO_SET_MODE\"}"),
         r"\[vehicles\] rejects: vehicle 7 does not exist"),
    ],
)
def test_bad_missions_give_one_line_naming_file_and_key(tmp_path, edit, message):
    old, new = edit
    assert old in GOOD
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace(old, new, 1))
    with pytest.raises(MissionError, match=message) as info:
        load_mission(path)
    text = str(info.value)
    assert "\n" not in text and str(path) in text


def test_unreadable_and_invalid_files(tmp_path):
    with pytest.raises(MissionError, match="no such mission file"):
        load_mission(tmp_path / "absent.toml")
    (tmp_path / "x.toml").write_text("[field\n")
    with pytest.raises(MissionError, match="not valid TOML"):
        load_mission(tmp_path / "x.toml")
    with pytest.raises(MissionError, match=r"\[field\]: missing"):
        parse_mission("[swarm]\ncount = 4\n")


def test_grid_path_is_relative_to_the_mission(tmp_path):
    import numpy as np

    np.save(tmp_path / "plume.npy", np.ones((3, 3)))
    path = tmp_path / "g.toml"
    path.write_text('[field]\nkind = "grid"\npath = "plume.npy"\nextent = [0, 10, 0, 10]\n')
    assert load_mission(path).field_model.extent == (0.0, 10.0, 0.0, 10.0)


def test_rejects_name_a_known_command(tmp_path):
    path = tmp_path / "r.toml"
    path.write_text(GOOD + '\n')
    text = GOOD.replace("[sensor]", 'rejects = [{vehicle = 3, command = "do_set_mode", count = 2}]'
                        "\n[sensor]")
    m = parse_mission(text, path)
    assert m.vehicles.rejects[0].command == "DO_SET_MODE" and m.vehicles.rejects[0].count == 2
    with pytest.raises(MissionError, match=r"rejects\[0\].command: expected a MAV_CMD name"):
        parse_mission(text.replace("do_set_mode", "fly_away"), path)


SHIPPED = sorted((Path(__file__).parents[1] / "missions").glob("*.toml"))
SWEEPS = [p for p in SHIPPED if p.stem.startswith("sweep-")]


@pytest.mark.parametrize("path", [p for p in SHIPPED if p not in SWEEPS], ids=lambda p: p.stem)
def test_every_shipped_mission_is_valid(path):
    m = load_mission(path)
    assert m.name == path.stem and m.field_model.source is not None
    if m.vehicles.kind == "endpoints":
        assert len(m.vehicles.endpoints) == m.swarm.count


@pytest.mark.parametrize("path", SWEEPS, ids=lambda p: p.stem)
def test_every_shipped_sweep_is_valid(path):
    from fleet.study.plan import load_sweep

    sweep = load_sweep(path)
    assert sweep.name == path.stem.removeprefix("sweep-") and len(sweep.cells) >= 4
    assert len(sweep.heatmap) == 2
