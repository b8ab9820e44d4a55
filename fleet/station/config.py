"""What the mission sequence itself needs of a mission: rates, times, layers, the end mode."""

from __future__ import annotations

from dataclasses import dataclass

from fleet.link.budget import LinkPlan, plan
from fleet.mission.layers import link_plan
from fleet.mission.spec import Mission


@dataclass(frozen=True)
class StationConfig:
    """The mission sequence's parameters. Times are seconds of vehicle time unless named wall.

    name: the mission's name, for the summary.
    rate_hz: control ticks per second, the mission's (the link budget paces the turn commands
        instead, `plan`).  duration: seeking time at most.
    epsilon: metres around the source.  hold: seconds within epsilon that end the mission early
        (0: fly the duration).
    end_mode: "LOITER" or "RTL", the mode the vehicles are left in.
    wait: wall seconds to wait for the vehicles at the start.  expected: how many to wait for.
    altitude, altitude_step: metres above home of the first altitude layer and between layers.
    vehicle_sensor: the readings are the aircraft's own NAMED_VALUE_FLOAT "FIELD" (else the
        field model at the reported positions).
    speed: m/s, the cruise speed u_r, for the straight-line bound of the summary.
    formation_margin: metres, 2 u_r / k_gamma: how far outside the members' spread a
        rejoining vehicle may be to enter the sums (fleet.core.formation).
    end_grace: s of vehicle time the end mode is retried for a vehicle that is lost.
    plan: what each aircraft's share of the radio carries (fleet.link.budget): the streams
        asked for and how often each aircraft may be sent a turn command; default no budget
        at `rate_hz`.
    """

    name: str
    rate_hz: float
    duration: float
    epsilon: float
    hold: float
    end_mode: str
    wait: float
    expected: int
    altitude: float
    altitude_step: float
    vehicle_sensor: bool
    speed: float
    formation_margin: float = 60.0
    end_grace: float = 15.0
    enforce_gcs: bool = False
    plan: LinkPlan | None = None

    def __post_init__(self) -> None:
        if self.plan is None:
            object.__setattr__(self, "plan", plan(0.0, self.rate_hz, self.vehicle_sensor))

    @classmethod
    def from_mission(cls, mission: Mission, expected: int | None = None) -> StationConfig:
        """The sequence of `mission`, waiting for `expected` vehicles (default its count)."""
        run, v = mission.run, mission.vehicles
        link = link_plan(mission)
        return cls(
            name=mission.name, rate_hz=link.tick_hz, duration=run.duration,
            epsilon=run.epsilon, hold=run.hold, end_mode="RTL" if run.end == "rtl" else "LOITER",
            wait=v.wait, expected=expected or mission.swarm.count, altitude=v.altitude,
            altitude_step=v.altitude_step, vehicle_sensor=mission.sensor.source == "vehicle",
            speed=mission.control.speed,
            formation_margin=2.0 * mission.control.speed / mission.control.k_gamma,
            enforce_gcs=mission.link.enforce_gcs, plan=link,
        )

    def stream_rates(self) -> dict[str, float]:
        """Hz of each message the station asks every vehicle for (0: stop it), as the link
        plan says (fleet.link.budget)."""
        return dict(self.plan.streams)

    def layer(self, index: int) -> float:
        """Metres above home of altitude layer `index` (0 the lowest)."""
        return self.altitude + index * self.altitude_step
