"""Random and mutated sweep files and run.json manifests (as replay reads them): each is either
refused in one line naming the file, or gives a plan (a mission) every part of which checks, as
test_mission_hostile does for mission files."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from fleet.errors import FleetError, MissionError
from fleet.mission.check import parse_mission
from fleet.mission.files import NAME_LENGTH
from fleet.mission.toml_text import dumps
from fleet.playback.session import recorded_mission
from fleet.study.plan import MAX_CELLS, load_sweep

ROOT = Path(__file__).resolve().parents[1]
SIM = (ROOT / "missions" / "paper-sim.toml").read_text()
KEYS = ["control.k_gamma", "sim.robots", "swarm.count", "sim.epsilons", "run.duration",
        "sim.outages", "name", "control.k_gama", "sensor.noise_std", ""]
WORDS = st.sampled_from(KEYS + ["sim", "live", "parquet", "csv", "one", "../../x", "a\0b",
                                str(ROOT / "missions" / "paper-sim.toml"), "/dev/zero",
                                "nope.toml", "2:15"])
SCALARS = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                    st.booleans(), WORDS, st.text(max_size=8))
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=3), max_leaves=6)
HEAD = st.dictionaries(st.sampled_from(["name", "mode", "mission", "seeds", "swarms", "format",
                                        "heatmap", "epsilon", "colour"]), VALUES, max_size=5)
AXES = st.dictionaries(st.sampled_from(KEYS), st.lists(SCALARS, max_size=3), max_size=3)
FIXED = st.dictionaries(st.sampled_from(KEYS), SCALARS, max_size=2)
VARIANTS = st.dictionaries(st.sampled_from(["drop", "gain"]), st.dictionaries(
    st.sampled_from(["a", "b"]), FIXED, max_size=2), max_size=1)
SETTINGS = settings(max_examples=120, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
RANDOM = st.fixed_dictionaries({}, optional={"sweep": HEAD, "fixed": FIXED, "axes": AXES,
                                             "variants": VARIANTS})
# nearly right: most of these plan, so that what a plan holds is checked too
PLAUSIBLE = st.fixed_dictionaries({"axes": st.dictionaries(
    st.sampled_from(["control.k_gamma", "sim.robots"]),
    st.lists(st.one_of(st.floats(0.01, 10.0), st.integers(-2, 30)), min_size=1, max_size=3),
    min_size=1)}, optional={"sweep": st.fixed_dictionaries({}, optional={
        "name": st.text(max_size=12), "swarms": st.integers(0, 50),
        "seeds": st.lists(st.integers(0, 5), min_size=1, max_size=2),
        "epsilon": st.sampled_from([1.0, 2.0, 3.0]),
        "heatmap": st.lists(st.sampled_from(["control.k_gamma", "sim.robots", "seed"]),
                            min_size=2, max_size=2)})})


@SETTINGS
@given(st.one_of(RANDOM, PLAUSIBLE), st.binary(max_size=6), st.integers(0, 400))
def test_random_and_mutated_sweep_files_fail_in_one_line_or_plan(tables, noise, cut):
    text = dumps(tables)
    if noise and cut % 2:
        text = text[:cut] + noise.decode("latin-1") + text[cut:]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "fuzz.toml"
        path.write_text(text, encoding="utf-8", errors="surrogateescape")
        try:
            plan = load_sweep(path)
        except FleetError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(f"{path}: "), str(exc)
            event("refused")
            return
    event("planned")
    assert 1 <= len(plan.cells) <= MAX_CELLS
    assert plan.name and "/" not in plan.name and "\0" not in plan.name
    assert len(plan.name) <= NAME_LENGTH and not plan.name.startswith(".")
    assert plan.mode in ("sim", "live") and plan.format in ("parquet", "csv")
    assert not plan.heatmap or (len(plan.heatmap) == 2 and set(plan.heatmap) <= set(plan.axes))
    assert plan.epsilon is None or plan.epsilon in plan.base.sim.epsilons
    for cell in plan.cells:
        parse_mission(cell.text)  # every cell's mission checks as a file does


MANIFEST_VALUES = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=8)),
    lambda inner: st.one_of(st.lists(inner, max_size=3),
                            st.dictionaries(st.text(max_size=4), inner, max_size=3)),
    max_leaves=8)
MISSION_TEXTS = st.one_of(
    st.just(SIM), MANIFEST_VALUES,
    st.tuples(st.integers(0, len(SIM)), st.text(max_size=6)).map(
        lambda cut: SIM[:cut[0]] + cut[1] + SIM[cut[0]:]))
MANIFESTS = st.one_of(
    st.fixed_dictionaries({"mission_text": MISSION_TEXTS}, optional={
        "mission_file": st.one_of(st.none(), st.text(max_size=12), MANIFEST_VALUES),
        "status": MANIFEST_VALUES, "summary": MANIFEST_VALUES}),
    MANIFEST_VALUES)


@SETTINGS
@given(MANIFESTS, st.binary(max_size=6), st.integers(0, 2000))
def test_random_and_mutated_run_json_fail_in_one_line_or_give_a_mission(manifest, noise, cut):
    text = json.dumps(manifest)
    if noise:
        text = text[:cut] + noise.decode("latin-1") + text[cut:]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "run.json"
        path.write_text(text, encoding="utf-8", errors="surrogateescape")
        try:
            mission = recorded_mission(Path(folder) / "session.tlog", None)
        except MissionError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(f"{path}: "), str(exc)
            event("refused")
            return
    event("read")
    assert mission is not None and mission.text == json.loads(text)["mission_text"]


BASE = (ROOT / "missions" / "gaussian-5.toml").read_text()
FIELD_KEYS = st.sampled_from(["kind", "peak", "centre", "std", "covariance", "matrix",
                              "components", "path", "extent", "fill", "colour"])
FIELD_VALUES = st.one_of(VALUES, st.sampled_from(["gaussian", "quadratic", "gaussian_sum",
                                                  "grid", "g.npy", "g.csv"]),
                         st.lists(st.dictionaries(FIELD_KEYS, VALUES, max_size=3), max_size=2))


@SETTINGS
@given(st.dictionaries(FIELD_KEYS, FIELD_VALUES, max_size=5))
def test_random_field_tables_fail_in_one_line_or_give_a_field_of_finite_values(table):
    import numpy as np

    text = BASE[:BASE.index("[field]")] + dumps({"field": table}) + BASE[BASE.index("[swarm]"):]
    try:
        mission = parse_mission(text, Path("fuzz.toml"))
    except MissionError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("fuzz.toml: "), str(exc)
        event("refused")
        return
    event("flown")
    values = mission.field_model.value(np.array([[0.0, 0.0], [800.0, 600.0]]))
    assert np.all(np.isfinite(values))
