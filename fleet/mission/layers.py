"""The configuration each layer takes, built from a mission: the one place that reads a Mission
for the controller, the sensor, the link, the turns, the recorder and the fakes.

The station and replay both build their parts here, so a replay recomputes with exactly the
controller the live run flew. Nothing here opens a file or a socket.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fleet import angles
from fleet.core.consensus import CommsConfig
from fleet.core.controller import ControllerConfig, SwarmController
from fleet.core.fields import describe, length_scale
from fleet.core.guidance import GuidanceConfig
from fleet.core.sensor import Sensor
from fleet.errors import MissionError
from fleet.link import budget, geo, network
from fleet.link.admit import AdmitPolicy
from fleet.link.budget import LinkPlan
from fleet.link.network import Network
from fleet.link.turns import TurnConfig
from fleet.mission.layout import layout
from fleet.mission.spec import Mission
from fleet.record.config import RecorderConfig


@dataclass(frozen=True)
class LinkConfig:
    """What the link needs of a mission: the ENU origin (lat, lon) degrees and the vehicles'
    speed-up the clock starts from (the fakes' is known; SITL's or an aircraft's is measured)."""

    origin: tuple[float, float]
    clock_rate: float


@dataclass(frozen=True)
class FakesConfig:
    """The fake autopilots of a mission: their command-line arguments (after `python -m
    fakes`), the endpoints the station connects to, and the field description they sense
    (`fleet.core.fields.describe`; None unless the sensor is vehicle-side)."""

    args: tuple[str, ...]
    endpoints: tuple[str, ...]
    field: dict | None


def max_turn_rate(mission: Mission, profile: str | None = None) -> float:
    """rad/s the controller saturates at: the mission's limit, and for the "ardupilot" profile
    also the rate of a coordinated turn at the roll limit, g tan(roll limit) / V."""
    c, v = mission.control, mission.vehicles
    rate = c.max_turn_rate
    if (profile or c.profile) == "ardupilot":
        rate = min(rate, float(angles.yaw_rate_for_bank(math.radians(v.roll_limit_deg), c.speed)))
    return rate


def controller_config(mission: Mission, k_gamma: float | None = None,
                      profile: str | None = None) -> ControllerConfig:
    """The controller `mission` flies, with optional what-if overrides of k_gamma (1/s) and the
    turn profile (replay's recompute)."""
    c, source = mission.control, mission.field_model.source
    if c.feed_forward == "exact":
        where = f"{mission.path}: " if mission.path is not None else ""
        raise MissionError(f'{where}[control] feed_forward: "exact" needs the field\'s gradient '
                           'at every vehicle, which only fleet sim has; use "estimate"')
    return ControllerConfig(
        k_gamma=c.k_gamma if k_gamma is None else k_gamma,
        max_rate=max_turn_rate(mission, profile), degenerate_below=c.degenerate_below,
        source=None if source is None else (float(source[0]), float(source[1])),
        epsilon=mission.run.epsilon, hold=mission.run.hold, feed_forward=c.feed_forward,
        feed_tau=c.feed_tau or 2.0 / link_plan(mission).command_hz,
        noise_std=mission.sensor.noise_std,
        guidance=guidance_config(mission, k_gamma, max_turn_rate(mission, profile)),
        gradient=c.gradient, comms=comms_config(mission), comms_seed=mission.swarm.seed + 1,
        steer=c.steer,
    )


def guidance_config(mission: Mission, k_gamma: float | None = None,
                    max_rate: float = math.inf) -> GuidanceConfig | None:
    """The noise-robust L_hat and the faint-plume search `mission` flies ([control] filter,
    search, search_after, search_spacing; [sensor] noise_std; the field model's scales), or
    None for the paper's law as it is. `k_gamma` overrides the mission's (1/s); `max_rate`
    is the turn-rate limit flown (rad/s, the search's spacing)."""
    config = guidance_settings(mission, k_gamma, max_rate)
    return None if config.plain else config


def guidance_settings(mission: Mission, k_gamma: float | None = None,
                      max_rate: float = math.inf, *, noise_std: float | None = None,
                      heading_noise: float = 0.0, filter: str | None = None,
                      search: str | None = None, gradient: str | None = None
                      ) -> GuidanceConfig:
    """The guidance of `mission` as guidance_config builds it, even when it is plain, with
    what-if overrides of the readings' noise std (field units), the filter and the search,
    and a bearing error on L_hat of up to `heading_noise` rad (fleet sim's sampled law), and
    of how L_hat is formed (`gradient`)."""
    c, field = mission.control, mission.field_model
    return GuidanceConfig(
        noise_std=mission.sensor.noise_std if noise_std is None else noise_std,
        heading_noise=heading_noise, filter=c.filter if filter is None else filter,
        search=c.search if search is None else search, search_after=c.search_after,
        search_spacing=c.search_spacing, hessian=field.hessian_bound,
        scale=length_scale(field), speed=c.speed,
        k_gamma=c.k_gamma if k_gamma is None else k_gamma, max_rate=max_rate,
        gradient=c.gradient if gradient is None else gradient)


def controller(mission: Mission, k_gamma: float | None = None,
               profile: str | None = None) -> SwarmController:
    """A fresh controller for `mission` (see controller_config), with its field for sigma at the
    centroid."""
    return SwarmController(controller_config(mission, k_gamma, profile), mission.field_model)


def comms_config(mission: Mission) -> CommsConfig | None:
    """The consensus settings of [comms] under [control] estimation = "consensus", else None."""
    if mission.control.estimation != "consensus":
        return None
    c = mission.comms
    return CommsConfig(model=c.model, range=c.range or math.inf, k=c.k, rounds=c.rounds,
                       loss=c.loss, step=c.step, warm=c.warm)


def sensor(mission: Mission) -> Sensor:
    """The model sensor of `mission`: its field with its seeded noise."""
    return Sensor(mission.field_model, mission.sensor.noise_std, mission.sensor.seed)


def expected_vehicles(mission: Mission, endpoints: list[str]) -> int:
    """How many vehicles the station waits for on `endpoints`: one per endpoint, or the
    swarm's count when a `udpin:` endpoint (which many vehicles can share) is among them."""
    if any(e.startswith("udpin:") for e in endpoints):
        return max(mission.swarm.count, len(endpoints))
    return len(endpoints)


def admit_policy(mission: Mission, endpoints: list[str]) -> AdmitPolicy:
    """Which aircraft may join `mission` flown on `endpoints` (fleet.link.admit): those it
    names (the fakes it starts are 1..count), one per endpoint but for a shared `udpin:`, late
    ones if it says so."""
    v = mission.vehicles
    sysids = v.sysids or (tuple(range(1, mission.swarm.count + 1)) if v.kind == "fake" else ())
    room = mission.swarm.count if not v.sysids else max(len(v.sysids), 1)
    capacity = {e: (room if e.startswith("udpin:") else 1) for e in endpoints}
    return AdmitPolicy(frozenset(sysids), capacity, late=v.late)


def link_plan(mission: Mission) -> LinkPlan:
    """The streams and control ticks that fit `mission`'s [link] budget (fleet.link.budget).

    Raises:
        MissionError: the budget is too small for any control at all.
    """
    try:
        return budget.plan(mission.link.budget, mission.control.rate_hz,
                           vehicle_sensor=mission.sensor.source == "vehicle",
                           signed=mission.signing_key_path is not None)
    except ValueError as exc:
        where = f"{mission.path}: " if mission.path is not None else ""
        raise MissionError(f"{where}[link] budget: {exc}") from None


def link_config(mission: Mission) -> LinkConfig:
    """The link's origin and initial clock rate for `mission`."""
    v = mission.vehicles
    return LinkConfig(origin=(v.home[0], v.home[1]),
                      clock_rate=v.speedup if v.kind == "fake" else 1.0)


def turn_config(mission: Mission) -> TurnConfig:
    """How `mission` turns its vehicles: its profile, roll limit and cruise speed."""
    return TurnConfig(profile=mission.control.profile,
                      roll_limit=math.radians(mission.vehicles.roll_limit_deg),
                      cruise_speed=mission.control.speed)


def start_positions(mission: Mission) -> tuple[np.ndarray, np.ndarray]:
    """Initial positions (N, 2) metres ENU and headings (N,) rad of the mission's fakes."""
    s = mission.swarm
    headings = np.radians(s.headings_deg) if s.headings_deg else None
    return layout(s.count, s.layout, s.centre, s.radius, s.seed,
                  s.positions if s.layout == "explicit" else None, headings)


def map_extent(mission: Mission) -> tuple[float, float, float, float]:
    """The map extent (xmin, xmax, ymin, ymax) metres: a grid field's own, else the swarm's
    known start (the fakes' positions, or the nominal centre for aircraft that start wherever
    they are) and the source, padded."""
    field = mission.field_model
    if field.extent is not None:
        return tuple(field.extent)
    if mission.vehicles.kind == "fake":
        pts = [start_positions(mission)[0]]
    else:
        pts = [np.array([mission.swarm.centre])]
    if field.source is not None:
        pts.append(np.asarray(field.source).reshape(1, 2))
    pts = np.concatenate(pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.25 * max(float(np.max(hi - lo)), 200.0)
    return (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad)


TRAIL_VEHICLES = 12  # up to this many vehicles, trails span the whole flight


def recorder_config(mission: Mission, trail_seconds: float | None = None) -> RecorderConfig:
    """What the recorder draws for `mission`: the field, the map extent, the source and its
    epsilon circle, trails of `trail_seconds` (default: the whole flight, shortened in
    proportion past TRAIL_VEHICLES vehicles, 10 s at the least, so a large swarm's map shows
    where it flies, not a tangle), the swarm's size and networks."""
    field, source = mission.field_model, mission.field_model.source
    count = mission.swarm.count
    if trail_seconds is None:
        trail_seconds = mission.run.duration * min(1.0, TRAIL_VEHICLES / count)
        trail_seconds = min(mission.run.duration, max(trail_seconds, 10.0))
    nets = networks(mission, list(vehicle_endpoints(mission)))
    return RecorderConfig(
        field=field, extent=map_extent(mission),
        source=None if source is None else (float(source[0]), float(source[1])),
        epsilon=mission.run.epsilon, trail_seconds=trail_seconds, vehicles=count,
        networks=tuple((n.name, n.id_offset, n.size) for n in nets),
        consensus=mission.control.estimation == "consensus",
    )


def vehicle_endpoints(mission: Mission) -> tuple[str, ...]:
    """The endpoints of a mission of SITL or real aircraft: its list, or its networks'."""
    v = mission.vehicles
    return tuple(e for n in v.networks for e in n.endpoints) or v.endpoints


def networks(mission: Mission, endpoints: list[str]) -> list[Network]:
    """The MAVLink networks `mission` flies on `endpoints` (fleet.link.network): its fakes split
    into networks of [vehicles] network_size (vehicle i, fleet id i + 1, on network
    i // network_size, whose aircraft all send to the station's `udpin:` endpoint k), or one
    network of the endpoints it names."""
    v = mission.vehicles
    if v.networks:
        return [network.Network(n.name, n.id_offset, n.endpoints) for n in v.networks]
    if v.kind != "fake":
        return [network.Network("net1", 0, tuple(endpoints))]
    parts = network.split(mission.swarm.count, v.network_size)
    if len(parts) == 1:
        return [network.Network("net1", 0, tuple(endpoints))]
    return [network.Network(f"net{k + 1}", offset, tuple(endpoints[k:k + 1]), size=n)
            for k, (offset, n) in enumerate(parts)]


# A network of fakes sends to the station's port base_port + 10 offset + GCS_PORT_SLOT: inside
# the block of its first aircraft's port, which the fakes leave free (they bind base + 10 i).
GCS_PORT_SLOT = 5


def fakes_config(mission: Mission, base_port: int | None = None) -> FakesConfig:
    """The fakes' arguments for `mission` (vehicle i: fleet id i + 1 on base_port + 10 i, at
    altitude layer altitude + i * altitude_step; past [vehicles] network_size, several
    networks, see `networks`)."""
    v, c = mission.vehicles, mission.control
    port = v.base_port if base_port is None else base_port
    positions, headings = start_positions(mission)
    args = [
        "--vehicles", str(len(positions)), "--base-port", str(port),
        "--speedup", f"{v.speedup:g}", "--seed", str(mission.swarm.seed),
        # "=" keeps argparse from reading a leading minus sign as an option.
        "--home=" + ",".join(f"{x:.9g}" for x in v.home),
        "--airspeed", f"{c.speed:g}", "--roll-limit", f"{v.roll_limit_deg:g}",
        "--roll-tau", f"{v.roll_tau:g}", f"--wind={v.wind[0]:g},{v.wind[1]:g}",
        "--profile", c.profile,
    ]
    if v.gust or v.wind_turn:
        args += ["--gust", f"{v.gust:g}", "--gust-tau", f"{v.gust_tau:g}",
                 f"--wind-turn={v.wind_turn:g}"]
    if len(positions) > v.network_size:
        args += ["--network-size", str(v.network_size)]
    compass = np.degrees(geo.alpha_to_yaw(headings)) % 360.0
    for i, ((east, north), hdg) in enumerate(zip(positions, compass, strict=True)):
        args.append(f"--start={east:.3f},{north:.3f},{v.altitude + i * v.altitude_step:.1f},"
                    f"{hdg:.2f}")
    field = None
    if mission.sensor.source == "vehicle":
        field = describe(mission.field_model)
        if mission.sensor.noise_std > 0:
            args += ["--field-noise", f"{mission.sensor.noise_std:g}"]
    for fault in v.faults:
        back = "never" if math.isinf(fault.back_at) else f"{fault.back_at:g}"
        args += ["--fault", f"{fault.vehicle}:{fault.silent_at:g}:{back}"]
    for reject in v.rejects:
        args += ["--reject", f"{reject.vehicle}:{reject.command}:{reject.count}"]
    for imp in v.impairments:
        who = "all" if imp.vehicle == 0 else str(imp.vehicle)
        settings = ",".join(f"{k}={getattr(imp, k):g}"
                            for k in ("loss", "latency", "jitter", "duplicate", "reorder"))
        args += ["--link", f"{who}:{imp.direction}:{settings}"]
    for r in v.reboots:
        args += ["--reboot", f"{r.vehicle}:{r.at:g}:{r.mode.upper()}:{r.down:g}"]
    for p in v.power_on:
        args += ["--power-on", f"{p.vehicle}:{p.at:g}"]
    if v.on_ground:
        args.append("--on-ground")
    if v.radio:
        args += ["--radio", f"{v.radio:g}"]
    if mission.signing_key_path is not None:
        args += ["--signing-key-file", str(mission.signing_key_path.resolve())]
    parts = network.split(len(positions), v.network_size)
    if len(parts) == 1:
        endpoints = tuple(f"udpout:127.0.0.1:{port + 10 * i}" for i in range(len(positions)))
    else:  # a network's aircraft all send to one station port, in the network's own block
        args += ["--gcs", f"127.0.0.1:{port + GCS_PORT_SLOT}"]
        endpoints = tuple(f"udpin:127.0.0.1:{port + 10 * offset + GCS_PORT_SLOT}"
                          for offset, _ in parts)
    return FakesConfig(tuple(args), endpoints, field)
