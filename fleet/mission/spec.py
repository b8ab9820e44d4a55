"""A mission as frozen dataclasses, one per section of the file.

A mission has the sections `[field]`, `[swarm]`, `[control]`, `[run]`, and optionally
`[vehicles]`, `[sensor]` and `[sim]`; the README documents every key and `fleet.mission.check`
validates them. The Mission object stays in this package and the entry points: every layer
takes its own configuration, built from it by `fleet.mission.layers`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from fleet.errors import MissionError
from fleet.mission.field_spec import FieldError, field_from_spec


@dataclass(frozen=True)
class SwarmSpec:
    """Where the swarm starts.

    count: number of vehicles (>= 3 for a non-degenerate geometry).
    layout: "random" (the paper's: random distances and angles around the centre), "circle",
        "line" (nearly collinear), or "explicit" (positions given).
    centre: initial centroid [east, north] metres. radius: largest distance from it, metres.
    positions: explicit [[east, north], ...] metres. headings_deg: initial headings, degrees
        counter-clockwise from East (the paper's angle); random when empty.
    seed: for the random layout and headings.
    """

    count: int = 5
    layout: str = "random"
    centre: tuple[float, float] = (0.0, 0.0)
    radius: float = 10.0
    positions: tuple[tuple[float, float], ...] = ()
    headings_deg: tuple[float, ...] = ()
    seed: int = 0


@dataclass(frozen=True)
class ControlSpec:
    """The control law's parameters.

    k_gamma: gain of omega = -k_gamma delta, 1/s. speed: u_r, m/s (the fakes' airspeed too).
    max_turn_rate: rad/s saturation (inf = none). rate_hz: station control rate in vehicle time.
    profile: "ardupilot" (bank via SET_ATTITUDE_TARGET roll) or "rate" (body yaw rate).
    degenerate_below: degeneracy measure under which the geometry is reported degenerate.
    feed_forward: "none" (the paper's A_i = 0), "estimate" (A ~ omega_d from the turn of m_d,
    fleet.core.feedforward) or "exact" (the analytic omega_d; fleet sim only). feed_tau: the
    estimate's low-pass time constant, seconds (0: two control ticks).
    filter: "none" (each tick's L_hat as it is) or "kalman" (the noise-robust L_hat of
    fleet.core.robust, from [sensor] noise_std). search: "none" or "square" (fly an expanding
    square where no gradient stands out of the noise, fleet.core.search); search_after:
    seconds untrusted before a search starts, search_spacing: the square's leg unit, metres
    (0: derived, see fleet.core.search).
    gradient: how L_hat is formed from the readings: "paper" (eq. 4), "curvature" (eq. 4
    less its curvature term, so the swarm closes on the source itself rather than where its
    formation's L_hat vanishes; four vehicles or more; fleet.core.seeking.reading_weights),
    "crosswind" (eq. 4 less the curvature across the swarm's wind estimate, a plume's; four
    vehicles or more; eq. 4 in a calm; fleet.core.gradients) or "whitened" (eq. 4 whitened by
    the formation's shape, so an elongated swarm flies along the gradient, not toward its long
    axis; fleet.core.gradients.whitened_offsets) or "whitened-curvature" (the curvature term
    taken out, then whitened; four vehicles or more).
    estimation: "central" (one m_d from every reading, the paper's) or "consensus" (each
    vehicle its own, by consensus with those [comms] lets it hear; fleet.core.consensus).
    steer: what delta_i is measured from, "course" (the ground track, from the reported ground
    velocity; the turn asked for is the course rate, fleet.core.steering) or "heading" (the
    nose, the paper's unicycle in still air). fleet sim's unicycles steer the same way.
    """

    k_gamma: float = 1.0
    speed: float = 1.0
    max_turn_rate: float = math.inf
    rate_hz: float = 10.0
    profile: str = "ardupilot"
    degenerate_below: float = 0.05
    feed_forward: str = "none"
    feed_tau: float = 0.0
    filter: str = "none"
    search: str = "none"
    search_after: float = 0.0
    search_spacing: float = 0.0
    gradient: str = "paper"
    estimation: str = "central"
    steer: str = "course"


@dataclass(frozen=True)
class CommsSpec:
    """Who hears whom under [control] estimation = "consensus" (fleet.core.consensus).

    model: "all", "range" (within `range` metres) or "knn" (the `k` nearest, either way round).
    rounds: consensus rounds per control tick. loss: the chance a message between two vehicles
    is lost in a round. step: a constant consensus step (0: Metropolis weights). warm: each
    tick starts from the last tick's estimates.
    """

    model: str = "all"
    range: float = 0.0
    k: int = 6
    rounds: int = 20
    loss: float = 0.0
    step: float = 0.0
    warm: bool = True


@dataclass(frozen=True)
class RunSpec:
    """How long and when to stop.

    duration: seconds of vehicle time at most. epsilon: metres, the source neighbourhood.
    hold: seconds the centroid must stay within epsilon to stop early (0 = run the duration).
    end: "loiter" or "rtl" when the mission ends. out: folder for run folders.
    """

    duration: float = 300.0
    epsilon: float = 1.0
    hold: float = 0.0
    end: str = "loiter"
    out: str = "runs"


@dataclass(frozen=True)
class FaultSpec:
    """A vehicle's link goes silent at `silent_at` and comes back at `back_at` (seconds of vehicle
    time since the mission started; inf = never)."""

    vehicle: int
    silent_at: float
    back_at: float = math.inf


@dataclass(frozen=True)
class RejectSpec:
    """A fake vehicle answers FAILED to its first `count` commands `command` (a MAV_CMD name
    such as "DO_SET_MODE", or a number) — to exercise the station's retry policy."""

    vehicle: int
    command: str
    count: int = 1


@dataclass(frozen=True)
class ImpairmentSpec:
    """A fake's radio link drops, delays, duplicates or reorders datagrams (fakes --link).

    vehicle: its system id, 0 for every vehicle. direction: "down" (to the station), "up"
    (from it) or "both". loss, duplicate, reorder: probabilities in [0, 1). latency, jitter:
    seconds of vehicle time (a delay of latency plus up to jitter)."""

    vehicle: int = 0
    direction: str = "both"
    loss: float = 0.0
    latency: float = 0.0
    jitter: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0


@dataclass(frozen=True)
class RebootSpec:
    """A fake's autopilot resets at `at` (seconds of the fakes' time): silent `down` seconds,
    then it boots (time_boot_ms from 0, only its heartbeat streamed) in `mode` ("" for the
    mode it flew, as ArduPilot's in-flight watchdog recovery)."""

    vehicle: int
    at: float
    mode: str = ""
    down: float = 2.0


@dataclass(frozen=True)
class PowerOnSpec:
    """A fake is powered on only at `at` (seconds of the fakes' time): a late joiner."""

    vehicle: int
    at: float


@dataclass(frozen=True)
class NetworkSpec:
    """One MAVLink network of SITL or real aircraft ([[vehicles.networks]]): its `name`, its
    `id_offset` (system id s on it is fleet id id_offset + s) and its `endpoints`."""

    name: str
    id_offset: int
    endpoints: tuple[str, ...]


@dataclass(frozen=True)
class VehiclesSpec:
    """Which aircraft fly the mission.

    kind: "fake" (the station starts `python -m fakes`) or "endpoints" (SITL or real aircraft).
    endpoints: connection strings ("udpout:127.0.0.1:14560", "tcp:127.0.0.1:5760", ...).
    speedup: fakes' simulation speed-up. base_port: fakes' first UDP port (vehicle i at +10 i).
    roll_limit_deg, roll_tau (s): fakes' bank limit and roll lag. wind: [east, north] m/s the
    fakes' air moves (SIM_WIND_SPD, SIM_WIND_DIR); gust: m/s, the standard deviation of each
    horizontal component of their gusts (SIM_WIND_TURB), gust_tau: s, the gusts' time constant;
    wind_turn: degrees a second the wind's direction veers (fakes.wind).
    altitude: first altitude layer, metres above home; altitude_step: metres between layers.
    home: [lat deg, lon deg, alt m] of the mission origin. on_ground: fakes start on the ground.
    wait: seconds (wall) to wait for vehicles before going on with those present (>= 3).
    faults: scheduled link faults of fakes. rejects: commands fakes refuse. impairments: lossy,
    slow or disordered links of fakes. reboots, power_on: autopilot resets and late power-ons
    (fault injection, see fleet.mission.fault_tables).
    sysids: the system ids that may join (empty: any aircraft; fakes are 1..count anyway).
    late: whether a vehicle first heard after seeking began may join.
    network_size: fakes a MAVLink network at most (fleet.link.network): a larger swarm flies
    as several networks, one fakes process each, vehicle i (fleet id i + 1) on network
    i // network_size.
    networks: kind "endpoints" on several MAVLink networks (NetworkSpec each), in place of
    `endpoints`; `sysids` then names fleet ids.
    radio: bytes per second of vehicle time of the one radio a network of fakes shares, both
    ways (python -m fakes --radio: datagrams queue for it, a full buffer of one second's worth
    drops them); 0: no radio limit. A 57600-baud telemetry radio carries about 5000.
    """

    kind: str = "fake"
    endpoints: tuple[str, ...] = ()
    speedup: float = 10.0
    base_port: int = 14560
    roll_limit_deg: float = 45.0
    roll_tau: float = 0.3
    wind: tuple[float, float] = (0.0, 0.0)
    gust: float = 0.0
    gust_tau: float = 10.0
    wind_turn: float = 0.0
    altitude: float = 100.0
    altitude_step: float = 10.0
    home: tuple[float, float, float] = (-35.363261, 149.165230, 584.0)
    on_ground: bool = False
    wait: float = 20.0
    faults: tuple[FaultSpec, ...] = ()
    rejects: tuple[RejectSpec, ...] = ()
    impairments: tuple[ImpairmentSpec, ...] = ()
    reboots: tuple[RebootSpec, ...] = ()
    power_on: tuple[PowerOnSpec, ...] = ()
    sysids: tuple[int, ...] = ()
    late: bool = True
    network_size: int = 250
    radio: float = 0.0
    networks: tuple[NetworkSpec, ...] = ()


@dataclass(frozen=True)
class LinkSpec:
    """How far the station trusts the wire (see fleet.link.signing, fleet.station.admission).

    signing_key_file: a MAVLink 2 signing key (64 hex digits or base64), relative to the
    mission file; the station signs everything it sends and checks what it receives, and the
    fakes it starts use the same key. require_signed: drop unsigned packets too (a bad signature
    is always dropped). enforce_gcs: at admission, set SYSID_MYGCS to the station's system id
    and SYSID_ENFORCE = 1, so that the aircraft carry out commands from the station only.
    budget: bytes per second per aircraft, both ways together, that the station plans its
    streams and control ticks to fit (fleet.link.budget; 1000 fits one telemetry radio with room
    to spare; 0: no budget).
    """

    signing_key_file: str = ""
    require_signed: bool = False
    enforce_gcs: bool = False
    budget: float = 1000.0


@dataclass(frozen=True)
class SensorSpec:
    """Where the readings come from: "model" (the field at the reported positions) or
    "vehicle" (the aircraft's NAMED_VALUE_FLOAT "FIELD"). noise_std: Gaussian noise added by the
    model sensor (or the fakes' sensor), field units. seed: noise seed."""

    source: str = "model"
    noise_std: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class SimSpec:
    """The offline simulator's experiment (`fleet sim`).

    swarms: how many random swarms. robots: per swarm. dynamics: "free", "unicycle" or "both".
    dt: fixed step, seconds. centroid_std: standard deviation of the random centroids, metres.
    radius: [min, max] distance of robots from their centroid, metres.
    epsilons: the neighbourhoods to report. k_gamma_compare: [low, high] gains for Figure 6.
    seed: random seed. heading: the unicycles' heading error, "wrapped" (in (-pi, pi], what
    the station flies) or "augmented" (the paper's eq. 9, fleet.sim.dynamics).
    sampled: fly the unicycles under the law sampled at [control] rate_hz with noisy readings
    ([sensor] noise_std), as the station does (fleet.sim.sampled); on whenever there is noise
    or a filter or a search. heading_noise_deg: the bound of a uniform angle error on L_hat
    at each tick, degrees (sampled only).
    integrator: how the continuous law is integrated (fleet.sim.experiment.INTEGRATORS):
    "rk45" (adaptive Dormand-Prince 5(4), a step size per swarm, to `rtol`; the steps shrink
    at the jumps of the wrapped heading error, so it agrees swarm by swarm with a tight
    solve_ivp), "rk4" (fixed steps of dt s: faster, but a step across a jump loses an order),
    or "auto": rk45 without a feed-forward, rk4 with one (fleet.sim.experiment.Experiment).
    rtol: rk45's relative and absolute tolerance, per state element as solve_ivp's.
    """

    swarms: int = 1000
    robots: int = 5
    dynamics: str = "both"
    dt: float = 0.01
    centroid_std: float = 20.0
    radius: tuple[float, float] = (1.0, 5.0)
    epsilons: tuple[float, ...] = (1.0, 2.0)
    k_gamma_compare: tuple[float, float] = (0.2, 5.0)
    seed: int = 0
    heading: str = "wrapped"
    sampled: bool = False
    heading_noise_deg: float = 0.0
    integrator: str = "auto"
    rtol: float = 1e-9


@dataclass(frozen=True)
class Mission:
    """A whole mission file, validated. `field` is the `[field]` table; `field_model` the model
    it names, built once (a grid file is read once per mission)."""

    name: str
    path: Path | None
    field: dict[str, Any]
    swarm: SwarmSpec = SwarmSpec()
    control: ControlSpec = ControlSpec()
    run: RunSpec = RunSpec()
    vehicles: VehiclesSpec = VehiclesSpec()
    sensor: SensorSpec = SensorSpec()
    sim: SimSpec = SimSpec()
    link: LinkSpec = LinkSpec()
    comms: CommsSpec = CommsSpec()
    text: str = field(default="", repr=False)
    # fleet.mission.check.parse_mission, which built it: a variant is checked as a file is,
    # and this module, imported by the checker, need not import it back
    reader: Callable[[str, Path | None], Mission] | None = field(default=None, repr=False,
                                                                  compare=False)

    @cached_property
    def field_model(self):
        """The field model this mission names (a fleet.core.fields Field); MissionError naming
        the key when the table is wrong."""
        base = self.path.parent if self.path is not None else None
        try:
            v = self.vehicles  # a plume is carried by the fakes' wind, read mid-layers
            middle = v.altitude + 0.5 * v.altitude_step * max(self.swarm.count - 1, 0)
            return field_from_spec(self.field, base, where=f"{self._where}[field]",
                                   defaults={"wind": v.wind, "altitude": middle})
        except FieldError as exc:
            text = str(exc)
            if not text.startswith(self._where):
                text = f"{self._where}[field] {text}"
            raise MissionError(text) from None

    def replace(self, changes: dict[str, Any] | None = None, /, **sections: dict[str, Any]
                ) -> Mission:
        """A variant of this mission, validated as a file would be: `changes` maps dotted keys
        to values ({"control.k_gamma": 1.0, "swarm.count": 7, "name": "gain-1"}), `sections`
        whole tables' keys (control={"k_gamma": 1.0}). Relative grid and key files still
        resolve against this mission's folder. Raises MissionError naming a bad key or value.
        """
        import tomllib

        from fleet.mission.toml_text import dumps

        if self.reader is None:
            raise MissionError("a Mission built by hand has no reader to check a variant with; "
                               "read it with fleet.parse_mission or fleet.load_mission")
        data = tomllib.loads(self.text) if self.text else {"field": dict(self.field)}
        for section, values in sections.items():
            data.setdefault(section, {}).update(values)
        for dotted, value in (changes or {}).items():
            section, _, name = dotted.rpartition(".")
            (data.setdefault(section, {}) if section else data)[name] = value
        return self.reader(dumps(data), self.path)

    @property
    def signing_key_path(self) -> Path | None:
        """The signing key file, resolved against the mission file's folder; None if unsigned."""
        name = self.link.signing_key_file
        if not name:
            return None
        path = Path(name).expanduser()
        if not path.is_absolute() and self.path is not None:
            path = self.path.parent / path
        return path

    @property
    def _where(self) -> str:
        return f"{self.path}: " if self.path is not None else ""
