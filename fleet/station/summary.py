"""What a run achieved, and the timing of its control ticks."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import asdict, dataclass, field

from fleet.records import LIST_ALL_BELOW, vehicle_list


@dataclass(frozen=True)
class TickStat:
    """Timing of one control tick, for benchmarks. Wall times are time.monotonic() seconds.

    t: vehicle seconds since seeking began. wall_tick: the tick started (telemetry snapshot).
    wall_newest: the newest position used arrived. wall_sent: the last turn command was sent.
    vehicles: how many vehicles were commanded.
    """

    t: float
    wall_tick: float
    wall_newest: float
    wall_sent: float
    vehicles: int


@dataclass
class Summary:
    """What a run achieved. Times are seconds of vehicle time since seeking began.

    vehicles: the vehicles that flew in the swarm's sums. lost: system id -> how often its
    link was lost. rejected: commands the vehicles refused or never acknowledged.
    straight_line_bound: (d0 - epsilon) / u_r, no faster swarm exists.
    seeking: system id -> seconds it flew in the sums. final: system id -> its state at the end
    (the end mode when confirmed in it, else how far its lifecycle had come). end_mode: the
    mode the vehicles were sent at the end. unconfirmed: system id -> why it is not confirmed
    in the end mode ("lost", "refused", "no answer"). bad_readings: system id -> telemetry
    readings dropped by fleet.link.sanity's rules. foreign: system id -> packets with its id
    dropped for coming from another address than its own (fleet.link.pinning). strays:
    system id -> packets dropped from a system the station refused or never admitted
    (fleet.link.admit). bad_packets: datagrams that were no MAVLink (junk, bad CRC, cut short).
    bad_signatures: signed packets dropped for a wrong signature, a replayed or stale timestamp;
    unsigned_dropped: unsigned packets dropped because signing is required (fleet.link.signing).
    link: the radio's share per aircraft: "budget" and "planned" bytes/s both ways, "tick_hz"
    the control rate flown, "command_hz" the most turn commands a second each aircraft may be
    sent and "commands" how many were sent in all (fleet.link.pacing), "per_vehicle" system id
    -> {"up", "down"} bytes/s of vehicle time measured, "median" the same over the aircraft
    (fleet.link.budget, fleet.link.traffic), "prediction" how far each new position report
    landed from the prediction from the one before: "median_m", "p95_m" and "reports"
    (fleet.core.predict). consensus: under [control] estimation = "consensus", "ticks",
    "split_fraction" (of the ticks the comms graph was in parts) and "worst_angle_deg"
    {"median", "p95", "max"}, each tick's largest angle of any vehicle's own m_d to the
    central one after the first second (fleet.core.onboard.OnboardStats); {} otherwise.
    wind: the swarm's wind estimate (fleet.core.wind) over the flight: "east", "north" and
    "speed" m/s, "from_deg" (where it comes from, clockwise from North), "spread" m/s (of the
    aircraft's own winds about it), "ground_speed" m/s made good along the line from the start
    to the source and "bound" s at that speed (fleet.station.windwatch); straight_line_bound
    is then that bound (None where the wind allows no progress); {} before any estimate.
    """

    mission: str
    converged: bool
    time_to_source: float | None
    final_distance: float
    duration: float
    reason: str
    vehicles: list[int]
    ticks: int
    lost: dict[int, int] = field(default_factory=dict)
    rejected: int = 0
    straight_line_bound: float | None = None
    seeking: dict[int, float] = field(default_factory=dict)
    final: dict[int, str] = field(default_factory=dict)
    end_mode: str = "LOITER"
    unconfirmed: dict[int, str] = field(default_factory=dict)
    bad_readings: dict[int, int] = field(default_factory=dict)
    foreign: dict[int, int] = field(default_factory=dict)
    strays: dict[int, int] = field(default_factory=dict)
    bad_packets: int = 0
    bad_signatures: int = 0
    unsigned_dropped: int = 0
    link: dict = field(default_factory=dict)
    consensus: dict = field(default_factory=dict)
    wind: dict = field(default_factory=dict)

    def lines(self) -> list[str]:
        """The summary as the few lines `fleet run` prints."""
        state = "converged" if self.converged else "did not converge"
        out = [f"{self.mission}: {state} ({self.reason}) after {self.duration:.1f} s of "
               f"vehicle time, {len(self.vehicles)} vehicles {self._ids()}"]
        if self.time_to_source is not None:
            out.append(self._time_line())
        if self.wind:
            out.append(self._wind_line())
        if math.isfinite(self.final_distance):
            out.append(f"final distance of the centroid to the source: {self.final_distance:.1f} m")
        if len(self.final) >= LIST_ALL_BELOW:
            out.append(self._vehicle_counts())
        elif self.final:
            out.append("vehicles: " + "; ".join(
                f"v{i}: {self.seeking.get(i, 0.0):.1f} s seeking, {state}"
                for i, state in self.final.items()))
        if self.lost:
            out.append("links lost: " + ", ".join(f"v{k} x{v}" for k, v in self.lost.items()))
        if self.rejected:
            out.append(f"rejected commands: {self.rejected}")
        if self.bad_readings:
            out.append("bad readings dropped: " + ", ".join(
                f"v{k} x{v}" for k, v in self.bad_readings.items()))
        if self.foreign:
            out.append("packets from foreign addresses dropped: " + ", ".join(
                f"v{k} x{v}" for k, v in self.foreign.items()))
        if self.strays:
            out.append("packets from refused or unknown systems dropped: " + ", ".join(
                f"{k} x{v}" for k, v in self.strays.items()))
        if self.bad_packets:
            out.append(f"undecodable datagrams dropped: {self.bad_packets}")
        if self.bad_signatures:
            out.append(f"badly signed or replayed packets dropped: {self.bad_signatures}")
        if self.unsigned_dropped:
            out.append(f"unsigned packets dropped (signing required): {self.unsigned_dropped}")
        if self.link.get("median"):
            m, budget = self.link["median"], self.link["budget"]
            cap = (f"budget {budget:g} B/s, {self.link['planned']:.0f} planned" if budget
                   else "no budget")
            out.append(f"link: {m['up']:.0f} B/s up, {m['down']:.0f} B/s down per aircraft "
                       f"(median; {cap}; control at {self.link['tick_hz']:.3g} Hz)")
        if self.link.get("prediction"):
            p = self.link["prediction"]
            out.append(f"prediction between reports: {p['median_m']:.2f} m median, "
                       f"{p['p95_m']:.2f} m p95 from each new report ({p['reports']} reports)")
        if self.consensus:
            c, a = self.consensus, self.consensus["worst_angle_deg"]
            out.append(f"consensus: each vehicle its own m_d; the farthest from the central m_d "
                       f"{a['median']:.2f} deg median over the ticks (p95 {a['p95']:.2f}, max "
                       f"{a['max']:.2f}); graph in parts at {100 * c['split_fraction']:.0f} % "
                       "of them")
        if self.unconfirmed:
            out.append(f"not confirmed in {self.end_mode}: "
                       + ", ".join(f"v{i} ({why})" for i, why in self.unconfirmed.items()))
        return out

    def _time_line(self) -> str:
        """The time to the source, against the straight-line bound (at the ground speed the
        wind allowed, when it was estimated)."""
        bound = ""
        if self.straight_line_bound:
            over = f" at {self.wind['ground_speed']:.1f} m/s over ground" if self.wind else ""
            bound = (f" (straight-line bound {self.straight_line_bound:.1f} s{over}, ratio "
                     f"{self.time_to_source / self.straight_line_bound:.2f})")
        return f"time to source: {self.time_to_source:.1f} s{bound}"

    def _wind_line(self) -> str:
        """The wind the swarm estimated, and what it allowed toward the source."""
        w = self.wind
        what = (f"wind: {w['speed']:.1f} m/s from {w['from_deg']:.0f} deg (the swarm's estimate "
                f"over the flight, spread {w['spread']:.1f} m/s)" if w["speed"] >= 0.05
                else "wind: calm (the swarm's estimate over the flight)")
        if math.isfinite(w["ground_speed"]) and w["ground_speed"] <= 0.0:
            what += "; it allows no progress toward the source"
        return what

    def _ids(self) -> str:
        """The vehicles as a list of ids, or for many as ranges of them ([v1-v1000])."""
        if len(self.vehicles) < LIST_ALL_BELOW:
            return str(self.vehicles)
        return f"[{vehicle_list(self.vehicles)}]"

    def _vehicle_counts(self) -> str:
        """The vehicles line of a large swarm: how many ended in each state, the median time in
        the sums; the exceptions (not in the end mode) are named on their own line."""
        counts = Counter(self.final.values())
        seeking = sorted(self.seeking.get(i, 0.0) for i in self.final)
        states = ", ".join(f"{n} {state}" for state, n in counts.most_common())
        return (f"vehicles: {len(self.final)}: {states}; median {seeking[len(seeking) // 2]:.1f} "
                "s seeking")

    def as_dict(self) -> dict:
        """The summary as plain data (JSON-ready but for non-finite floats)."""
        return asdict(self)
