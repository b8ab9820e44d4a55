"""Mission files: TOML read with `tomllib`, validated into the frozen dataclasses of
`fleet.mission.spec`.

Any unknown key, wrong type or out-of-range value raises MissionError naming the file, the key
and what was expected.
"""

from __future__ import annotations

import ipaddress
import math
import socket
from dataclasses import fields
from pathlib import Path
from typing import Any

from fleet.core import consensus, feedforward, robust, search, seeking, steering
from fleet.core.gradients import FITTED
from fleet.errors import LinkError, MissionError
from fleet.link.budget import plan
from fleet.link.endpoint import parse_endpoint
from fleet.link.signing import KeyFileError, load_key
from fleet.mission.fault_tables import TABLES, read_tables
from fleet.mission.files import parse_toml, read_text, safe_name
from fleet.mission.networks import read_networks
from fleet.mission.ranges import MAX_TOP_LAYER, RANGES
from fleet.mission.spec import (
    CommsSpec,
    ControlSpec,
    LinkSpec,
    Mission,
    RunSpec,
    SensorSpec,
    SimSpec,
    SwarmSpec,
    VehiclesSpec,
)

_NUMBER = (int, float)

_CHOICES = {
    ("swarm", "layout"): ("random", "circle", "line", "explicit"),
    ("control", "profile"): ("ardupilot", "rate"),
    ("control", "feed_forward"): feedforward.MODES,
    ("control", "filter"): robust.FILTERS,
    ("control", "search"): search.MODES,
    ("control", "gradient"): seeking.GRADIENTS,
    ("control", "estimation"): ("central", "consensus"),
    ("control", "steer"): steering.STEERS,
    ("comms", "model"): consensus.MODELS,
    ("run", "end"): ("loiter", "rtl"),
    ("vehicles", "kind"): ("fake", "endpoints"),
    ("sensor", "source"): ("model", "vehicle"),
    ("sim", "dynamics"): ("free", "unicycle", "both"),
    ("sim", "heading"): ("wrapped", "augmented"),
    ("sim", "integrator"): ("auto", "rk45", "rk4"),
}

SECTIONS = {"swarm": SwarmSpec, "control": ControlSpec, "run": RunSpec,
            "vehicles": VehiclesSpec, "sensor": SensorSpec, "sim": SimSpec, "link": LinkSpec,
            "comms": CommsSpec}  # the tables of a mission besides [field], by their name
MAX_VEHICLES = 254  # MAVLink system ids 1..255, 255 being the ground station


class _Checker:
    def __init__(self, where: str):
        self.where = where

    def fail(self, key: str, message: str) -> MissionError:
        return MissionError(f"{self.where}{key}: {message}")

    def convert(self, section: str, name: str, value: Any, default: Any) -> Any:
        key = f"[{section}] {name}"
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise self.fail(key, f"expected true or false, got {value!r}")
            return value
        if isinstance(default, int) and not isinstance(default, bool):
            if isinstance(value, bool) or not isinstance(value, int):
                raise self.fail(key, f"expected an integer, got {value!r}")
            return value
        if isinstance(default, float):
            if isinstance(value, bool) or not isinstance(value, _NUMBER):
                raise self.fail(key, f"expected a number, got {value!r}")
            if not math.isfinite(value) and (section, name) != ("control", "max_turn_rate"):
                raise self.fail(key, f"expected a finite number, got {value!r}")
            return float(value)
        if isinstance(default, str):
            if not isinstance(value, str):
                raise self.fail(key, f"expected a string, got {value!r}")
            choices = _CHOICES.get((section, name))
            if choices and value not in choices:
                raise self.fail(key, f"expected one of {', '.join(choices)}, got {value!r}")
            return value
        if isinstance(default, tuple):
            return self.sequence(section, name, value)
        raise self.fail(key, f"unsupported value {value!r}")

    def numbers(self, key: str, value: Any, length: int | None = None,
                limits: tuple[float, float, str] | None = None) -> tuple[float, ...]:
        if not isinstance(value, list) or not all(
            isinstance(v, _NUMBER) and not isinstance(v, bool) for v in value
        ):
            raise self.fail(key, f"expected a list of numbers, got {value!r}")
        if length is not None and len(value) != length:
            raise self.fail(key, f"expected {length} numbers, got {len(value)}")
        for v in value:
            self.within(key, float(v), limits)
        return tuple(float(v) for v in value)

    def within(self, key: str, value: float, limits: tuple[float, float, str] | None) -> None:
        """MissionError naming `key` unless `value` lies in `limits` (low, high, what)."""
        if limits is None:
            return
        low, high, what = limits
        if not low <= value <= high:  # NaN fails too
            raise self.fail(key, f"expected {what} in [{_number(low)}, {_number(high)}], got "
                                 f"{value!r}")

    def sequence(self, section: str, name: str, value: Any) -> tuple:
        key = f"[{section}] {name}"
        pairs = {("swarm", "centre"), ("vehicles", "wind"), ("sim", "radius"),
                 ("sim", "k_gamma_compare")}
        limits = RANGES.get((section, name))
        if (section, name) in pairs:
            return self.numbers(key, value, 2, limits)
        if (section, name) == ("vehicles", "home"):
            return self.numbers(key, value, 3)
        if (section, name) in {("swarm", "headings_deg"), ("sim", "epsilons")}:
            return self.numbers(key, value, None, limits)
        if (section, name) == ("swarm", "positions"):
            if not isinstance(value, list):
                raise self.fail(key, f"expected a list of [east, north] pairs, got {value!r}")
            return tuple(self.numbers(f"{key}[{i}]", p, 2, limits) for i, p in enumerate(value))
        if (section, name) == ("vehicles", "endpoints"):
            return self.endpoints(key, value)
        if (section, name) == ("vehicles", "sysids"):
            return self.sysids(key, value)
        if (section, name) == ("vehicles", "networks"):
            return read_networks(self.fail, key, value)
        if section == "vehicles" and name in TABLES:
            return read_tables(self.fail, key, name, value)
        raise self.fail(key, f"unsupported list {value!r}")

    def sysids(self, key: str, value: Any) -> tuple[int, ...]:
        """MAVLink system ids of aircraft (1..254, 255 is the station's), none twice."""
        if not isinstance(value, list) or not all(
                isinstance(v, int) and not isinstance(v, bool) for v in value):
            raise self.fail(key, f"expected a list of system ids, got {value!r}")
        for i, v in enumerate(value):
            if not 1 <= v <= 254:
                raise self.fail(f"{key}[{i}]", f"expected a system id in [1, 254], got {v}")
            if v in value[:i]:
                raise self.fail(f"{key}[{i}]", f"system id {v} is named twice")
        return tuple(value)

    def endpoints(self, key: str, value: Any) -> tuple[str, ...]:
        """Connection strings, each parsed (scheme, host, port) and none twice."""
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.fail(key, f"expected a list of connection strings, got {value!r}")
        seen = {}
        for i, spec in enumerate(value):
            try:
                kind, host, port = parse_endpoint(spec)
            except LinkError as exc:
                raise self.fail(f"{key}[{i}]", str(exc)) from None
            parsed = (kind, _host(host), port)
            if parsed in seen:
                raise self.fail(f"{key}[{i}]", f"{spec!r} is the same endpoint as "
                                               f"{key}[{seen[parsed]}]")
            seen[parsed] = i
        return tuple(value)

    def section(self, cls, section: str, table: Any):
        if not isinstance(table, dict):
            raise self.fail(f"[{section}]", f"expected a table, got {table!r}")
        known = {f.name: f.default for f in fields(cls)}
        values = {}
        for name, value in table.items():
            if name not in known:
                raise self.fail(
                    f"[{section}] {name}",
                    f"unknown key (expected one of: {', '.join(sorted(known))})",
                )
            values[name] = self.convert(section, name, value, known[name])
            if isinstance(values[name], int | float) and not isinstance(values[name], bool):
                self.within(f"[{section}] {name}", values[name], RANGES.get((section, name)))
        return cls(**values)


def parse_mission(text: str, path: Path | None = None, read_key: bool = True) -> Mission:
    """Validate mission TOML `text` (from `path`, used in messages and to resolve grid and key
    files); `read_key` False skips reading the signing key (a replay needs none: its tlog holds
    only what the station accepted)."""
    where = f"{path}: " if path is not None else ""
    check = _Checker(where)
    data = parse_toml(text, where, MissionError)
    top = {"name", "description", "field", "swarm", "control", "run", "vehicles", "sensor", "sim",
           "link", "comms"}
    for key in data:
        if key not in top:
            raise check.fail(key, f"unknown key (expected one of: {', '.join(sorted(top))})")
    if "field" not in data:
        raise check.fail("[field]", "missing: every mission needs a [field] table; a minimal "
                                    "mission is: [field] kind = \"gaussian\" std = 10.0")
    name = data.get("name", path.stem if path is not None else "mission")
    if not isinstance(name, str) or not name:
        raise check.fail("name", f"expected a non-empty string, got {name!r}")
    name = safe_name(name, "mission")  # it names the run folders
    if not isinstance(data.get("description", ""), str):
        raise check.fail("description", "expected a string")
    sections = {name: check.section(cls, name, data.get(name, {}))
                for name, cls in SECTIONS.items()}
    mission = Mission(
        name=name, path=path,
        field=dict(data["field"]) if isinstance(data["field"], dict) else data["field"],
        **sections, text=text, reader=parse_mission)
    _cross_check(mission, check)
    if read_key and mission.signing_key_path is not None:
        try:
            load_key(mission.signing_key_path)  # read now, so a bad file fails at load
        except KeyFileError as exc:
            raise check.fail("[link] signing_key_file", str(exc)) from None
    _ = mission.field_model  # built once, here: a bad table fails at load
    return mission


def _check_comms(m: Mission, check: _Checker) -> None:
    if m.comms.model == "range" and not m.comms.range > 0:
        raise check.fail("[comms] range", "model 'range' needs the metres a vehicle hears within")
    if m.control.estimation == "consensus" and m.control.gradient != "paper":
        raise check.fail("[control] gradient", "'consensus' forms eq. 4 by averages with the "
                         f"robots heard; it takes gradient 'paper', not {m.control.gradient!r}")
    if m.control.estimation == "consensus" and (
            m.control.filter, m.control.search, m.control.feed_forward) != ("none",) * 3:
        raise check.fail("[control] estimation", "'consensus' flies each vehicle's own m_d: "
                         "it takes no filter, search or feed_forward")


def _cross_check(m: Mission, check: _Checker) -> None:
    s = m.swarm
    _check_comms(m, check)
    if m.control.gradient in FITTED and min(s.count, m.sim.robots) < 4:
        which = "[swarm] count" if s.count < 4 else "[sim] robots"
        raise check.fail("[control] gradient", f"{m.control.gradient!r} fits four unknowns and "
                         f"needs four vehicles or more, but {which} is "
                         f"{min(s.count, m.sim.robots)}")
    if s.layout == "explicit":
        if not s.positions:
            raise check.fail("[swarm] positions", "layout 'explicit' needs positions")
        if len(s.positions) != s.count:
            raise check.fail(
                "[swarm] positions", f"has {len(s.positions)} entries but count is {s.count}"
            )
    if s.headings_deg and len(s.headings_deg) != s.count:
        raise check.fail(
            "[swarm] headings_deg", f"has {len(s.headings_deg)} entries but count is {s.count}"
        )
    if m.vehicles.networks:
        _check_networks(m, check)
    elif m.vehicles.kind == "endpoints":
        if not m.vehicles.endpoints:
            raise check.fail("[vehicles] endpoints", "kind 'endpoints' needs at least one endpoint")
        shared = any(e.startswith("udpin:") for e in m.vehicles.endpoints)
        if not shared and len(m.vehicles.endpoints) < 3:
            raise check.fail(
                "[vehicles] endpoints",
                f"the swarm needs at least 3 vehicles, got {len(m.vehicles.endpoints)}",
            )
        if shared and s.count < 3:  # a udpin: endpoint may carry them all: count says how many
            raise check.fail("[swarm] count",
                             f"the swarm needs at least 3 vehicles, got {s.count}")
    elif s.count < 3:
        raise check.fail("[swarm] count", f"the swarm needs at least 3 vehicles, got {s.count}")
    if s.count > MAX_VEHICLES and m.vehicles.kind != "fake" and not m.vehicles.networks:
        raise check.fail("[swarm] count", f"at most {MAX_VEHICLES} vehicles on one MAVLink "
                                          f"network (system ids 1..255, 255 is the station's), "
                                          f"got {s.count}")
    for key in TABLES:
        for item in getattr(m.vehicles, key):
            if item.vehicle > s.count:
                raise check.fail(f"[vehicles] {key}",
                                 f"vehicle {item.vehicle} does not exist (count is {s.count})")
    lat, lon, alt = m.vehicles.home
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0 and -500.0 <= alt <= 10000.0):
        raise check.fail("[vehicles] home", f"expected [lat, lon, alt] with lat in [-90, 90], "
                                            f"lon in [-180, 180] and alt in [-500, 10000] m, got "
                                            f"{list(m.vehicles.home)}")
    v = m.vehicles
    top = v.altitude + (max(s.count, len(v.endpoints)) - 1) * v.altitude_step
    if top > MAX_TOP_LAYER:
        raise check.fail("[vehicles] altitude_step", f"the top layer would be {top:g} m above "
                                                     f"home; at most {MAX_TOP_LAYER:g} m")
    _check_sim(m, check)
    check_base_port(m.vehicles.base_port, s.count, check.fail)
    _joinable(m, check)
    if m.link.require_signed and m.signing_key_path is None:
        raise check.fail("[link] require_signed", "needs [link] signing_key_file")
    _check_budget(m, check)


def _check_sim(m: Mission, check: _Checker) -> None:
    """The checks of [sim] that span its keys."""
    lo, hi = m.sim.radius
    if not 0 < lo <= hi:
        raise check.fail("[sim] radius", f"expected 0 < min <= max, got {[lo, hi]}")
    if not m.sim.epsilons:
        raise check.fail("[sim] epsilons", "expected at least one neighbourhood, got []")
    if any(e <= 0 for e in m.sim.epsilons):
        raise check.fail("[sim] epsilons", f"must all be positive, got {list(m.sim.epsilons)}")
    if m.sim.robots < 3:
        raise check.fail("[sim] robots", f"the swarm needs at least 3 robots, got {m.sim.robots}")


def _joinable(m: Mission, check: _Checker) -> None:
    """The aircraft `[vehicles] sysids` names can join: otherwise the link waits for them and
    gives up ("only 0 of N vehicles answered", exit 3) where the file is at fault."""
    v = m.vehicles
    single = [e for e in v.endpoints if not e.startswith("udpin:")]
    if v.kind == "endpoints" and len(single) > MAX_VEHICLES:  # the endpoints are one network
        raise check.fail("[vehicles] endpoints", f"{len(single)} endpoints of one aircraft "
                         f"each, but a MAVLink network has {MAX_VEHICLES} aircraft system ids")
    if not v.sysids:
        return
    if v.kind == "fake":  # the fakes are 1..count
        for i, sysid in enumerate(v.sysids):
            if sysid > m.swarm.count:
                raise check.fail(f"[vehicles] sysids[{i}]", f"the fakes this mission starts are "
                                 f"system ids 1..{m.swarm.count}, got {sysid}")
    if len(v.sysids) < 3:
        raise check.fail("[vehicles] sysids", f"names {len(v.sysids)} system ids; the swarm "
                                              "needs at least 3")
    if v.kind == "endpoints" and len(v.sysids) < len(single):
        raise check.fail("[vehicles] sysids", f"names {len(v.sysids)} system ids for "
                         f"{len(single)} endpoints of one aircraft each: the rest could never "
                         "join")


def _host(host: str) -> str:
    """One spelling of a host, so that an endpoint named twice is found: localhost and the
    numeric forms of an address (127.1, ::ffff:127.0.0.1) as the address. Other names stay as
    written: resolving them would wait on DNS at load."""
    if host.lower() in ("localhost", "localhost.localdomain"):
        return "127.0.0.1"
    try:
        address = ipaddress.ip_address(host.strip("[]"))
        mapped = getattr(address, "ipv4_mapped", None)
        return str(mapped or address)
    except ValueError:
        pass
    try:
        return socket.inet_ntoa(socket.inet_aton(host))
    except OSError:
        return host.lower()


def _check_networks(m: Mission, check: _Checker) -> None:
    """[[vehicles.networks]]: aircraft of kind "endpoints" only, in place of the endpoints
    list, at most 254 of them a network."""
    v, key = m.vehicles, "[vehicles] networks"
    if v.kind != "endpoints":
        raise check.fail(key, "names the networks of kind 'endpoints' (fakes split into "
                              "networks by themselves: see network_size)")
    if v.endpoints:
        raise check.fail("[vehicles] endpoints", "give the endpoints in [[vehicles.networks]] "
                                                 "when there are networks, not both")
    if m.swarm.count < 3 or m.swarm.count > MAX_VEHICLES * len(v.networks):
        raise check.fail("[swarm] count", f"expected 3..{MAX_VEHICLES * len(v.networks)} "
                                          f"vehicles on {len(v.networks)} networks, got "
                                          f"{m.swarm.count}")


def _check_budget(m: Mission, check: _Checker) -> None:
    """The link budget carries at least one control tick a second (fleet.link.budget)."""
    try:  # the plan's own refusal, so the mission and the station say the same
        plan(m.link.budget, m.control.rate_hz, vehicle_sensor=m.sensor.source == "vehicle",
             signed=m.signing_key_path is not None)
    except ValueError as exc:
        raise check.fail("[link] budget", str(exc)) from None


def check_base_port(port: int, count: int, fail) -> None:
    """Vehicle i of `count` listens on port + 10 i: all of them must be valid unprivileged
    ports. `fail(key, message)` builds the error."""
    top = 65535 - 10 * max(count - 1, 0)
    if not 1024 <= port <= top:
        raise fail("[vehicles] base_port", f"expected 1024..{top} for {count} vehicles "
                                           f"(vehicle i on base_port + 10 i), got {port}")


def _number(x: float) -> str:
    """x as written in a mission file: whole numbers without a point."""
    return str(int(x)) if math.isfinite(x) and x == int(x) and abs(x) < 1e15 else f"{x:g}"


def load_mission(path: str | Path) -> Mission:
    """Read and validate a mission file; MissionError (one line, naming the file) on any fault."""
    path = Path(path)
    return parse_mission(read_text(path, "mission file", MissionError), path)
