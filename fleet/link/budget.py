"""The link budget: which telemetry streams, and how many control ticks, one aircraft's share of a
radio carries.

A SiK/RFD900-class telemetry radio at 57600 baud moves about 5 kB/s for both directions together,
and a multipoint network shares that among its aircraft (DESIGN.md, Scale and link budget). A
mission gives each aircraft a budget in bytes per second, both ways together; `plan` spends it on
what the law and the safety checks read, and nothing else:

- always: both heartbeats (the aircraft's, and the station's, which ArduPlane's GCS failsafe
  watches), 1 Hz each; EXTENDED_SYS_STATE (landed or not), VFR_HUD (the airspeed a bank is
  planned with and the wind's air-data triangle) and WIND (the autopilot's own wind estimate,
  fleet.core.wind) at a slow status rate;
- per turn command: one SET_ATTITUDE_TARGET and POSITIONS_PER_COMMAND GLOBAL_POSITION_INT (the
  position, the ground velocity and the heading, hdg), plus as many NAMED_VALUE_FLOAT readings
  when the aircraft carry the sensor. Commands go at most at the mission's control rate, or
  less where the budget cannot carry it (`command_hz`); the control tick itself keeps the
  mission's rate and flies each aircraft's state predicted from its last report
  (fleet.core.predict), and an aircraft is sent a command only when its bank changed by
  fleet.link.pacing.BANK_STEP, within its share, or to refresh a held one (fleet.link.pacing);
- ATTITUDE (the bank, for the record) only where room is left;
- the streams ArduPilot sends unasked that nothing reads (SYS_STATUS, SYSTEM_TIME, GPS_RAW_INT,
  LOCAL_POSITION_NED) are stopped.

Only HEADROOM of the budget is planned: the rest carries command ACKs, parameter reads, retries
and the radio's own framing. Budget 0 is no budget: the streams of an unbudgeted link (positions
at twice the control rate, ATTITUDE at the control rate) and a command to every aircraft every
tick.

Sizes are MAVLink 2 frames: a 10-byte header, the payload without its extensions, a 2-byte CRC
and, when signed, a 13-byte signature. No I/O here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.link.pacing import BANK_STEP, REFRESH

HEADROOM = 0.8
POSITIONS_PER_COMMAND = 1.5  # reports per turn command: what was measured, then predicted
STATUS_HZ = 1.0  # EXTENDED_SYS_STATE and VFR_HUD
LEAN_STATUS_HZ = 0.25  # ... under a budget of LEAN_BELOW B/s
LEAN_BELOW = 600.0
MIN_TICK_HZ = 1.0  # well inside ArduPlane's 3 s GUIDED hold
MIN_ATTITUDE_HZ = 1.0
HEADER, CRC, SIGNATURE = 10, 2, 13
STOPPED = ("SYS_STATUS", "SYSTEM_TIME", "GPS_RAW_INT", "LOCAL_POSITION_NED")


def command_spacing(budget: float, signed: bool = False) -> float:
    """Seconds of vehicle time between two commands to one aircraft that keep a command and its
    COMMAND_ACK within the budget's spare share (1 - HEADROOM); 0 without a budget."""
    if not budget:
        return 0.0
    exchange = frame_bytes("COMMAND_LONG", signed) + frame_bytes("COMMAND_ACK", signed)
    return exchange / ((1.0 - HEADROOM) * budget)


def frame_bytes(name: str, signed: bool = False) -> int:
    """Bytes on the wire of one MAVLink 2 message `name` ("GLOBAL_POSITION_INT", ...), its
    payload without the (zero, so truncated) extension fields."""
    cls = getattr(mavlink, f"MAVLink_{name.lower()}_message")
    return HEADER + cls.unpacker.size + CRC + (SIGNATURE if signed else 0)


@dataclass(frozen=True)
class LinkPlan:
    """What one aircraft's share of the radio carries.

    budget: bytes/s per aircraft both ways (0: none). tick_hz: control ticks per second of
    vehicle time (the mission's rate). command_hz: turn commands per second each aircraft may
    be sent at most (tick_hz without a budget, when each is sent one every tick). streams:
    message name -> Hz asked of the aircraft with MAV_CMD_SET_MESSAGE_INTERVAL; 0 stops the
    stream. planned: bytes/s per aircraft both ways that the plan costs at most (heartbeats,
    streams and commands at command_hz). asked_hz: the mission's rate.
    """

    budget: float
    tick_hz: float
    asked_hz: float
    streams: dict[str, float]
    planned: float
    command_hz: float = 0.0

    def __post_init__(self) -> None:
        if not self.command_hz:
            object.__setattr__(self, "command_hz", self.tick_hz)

    @property
    def command_step(self) -> float:
        """The bank change (rad) worth a command: fleet.link.pacing.BANK_STEP under a budget,
        0 (a command every tick) without."""
        return BANK_STEP if self.budget else 0.0

    @property
    def command_spacing(self) -> float:
        """Seconds of vehicle time per turn command each aircraft's share earns (0: none)."""
        return 1.0 / self.command_hz if self.budget else 0.0

    def describe(self) -> str:
        """One line for the console: the budget and what it buys."""
        rates = ", ".join(f"{name} {hz:.3g} Hz" for name, hz in self.streams.items() if hz > 0)
        if not self.budget:
            return f"no link budget: control at {self.tick_hz:g} Hz; streams {rates}"
        turns = (f"a turn command on a {math.degrees(self.command_step):g} deg bank change, "
                 f"at most {self.command_hz:.3g} Hz and at least every {REFRESH:g} s")
        return (f"link budget {self.budget:g} B/s per aircraft, {self.planned:.0f} planned: "
                f"control at {self.tick_hz:g} Hz on predicted states, {turns}; streams {rates}")


def unbudgeted_streams(rate_hz: float, vehicle_sensor: bool) -> dict[str, float]:
    """The streams of a link without a budget: positions (with the heading) at twice the control
    rate, so each tick has one at most half a period old; ATTITUDE for the bank at the control
    rate; the aircraft's readings as fast as the positions."""
    rate = max(2.0 * rate_hz, 10.0)
    rates = {"GLOBAL_POSITION_INT": rate, "ATTITUDE": max(rate_hz, 5.0), "VFR_HUD": 2.0,
             "SYS_STATUS": 1.0, "EXTENDED_SYS_STATE": 1.0, "WIND": 1.0}
    if vehicle_sensor:
        rates["NAMED_VALUE_FLOAT"] = rate
    return rates


def _cost(streams: dict[str, float], tick_hz: float, signed: bool) -> float:
    """Bytes/s both ways: the heartbeats, `streams` and one turn command per tick."""
    heartbeats = 2 * frame_bytes("HEARTBEAT", signed)
    command = tick_hz * frame_bytes("SET_ATTITUDE_TARGET", signed)
    return heartbeats + command + sum(hz * frame_bytes(name, signed)
                                      for name, hz in streams.items())


def minimum_budget(vehicle_sensor: bool = False, signed: bool = False) -> float:
    """The smallest budget (bytes/s per aircraft) that carries MIN_TICK_HZ control ticks."""
    return _cost(_lean(MIN_TICK_HZ, 0.0, LEAN_STATUS_HZ, vehicle_sensor), MIN_TICK_HZ,
                 signed) / HEADROOM


def _lean(tick_hz: float, attitude_hz: float, status_hz: float, vehicle_sensor: bool
          ) -> dict[str, float]:
    positions = POSITIONS_PER_COMMAND * tick_hz
    streams = {"GLOBAL_POSITION_INT": positions, "ATTITUDE": attitude_hz,
               "VFR_HUD": status_hz, "EXTENDED_SYS_STATE": status_hz, "WIND": status_hz}
    if vehicle_sensor:
        streams["NAMED_VALUE_FLOAT"] = positions
    streams.update(dict.fromkeys(STOPPED, 0.0))
    return streams


def plan(budget: float, rate_hz: float, vehicle_sensor: bool = False, signed: bool = False
         ) -> LinkPlan:
    """The streams and tick rate that fit `budget` bytes/s per aircraft (0: no budget) for a
    mission asking `rate_hz` control ticks per second of vehicle time.

    Raises:
        ValueError: the budget cannot carry MIN_TICK_HZ ticks (the message names the least that
            can).
    """
    if not budget:
        streams = unbudgeted_streams(rate_hz, vehicle_sensor)
        return LinkPlan(0.0, rate_hz, rate_hz, streams, _cost(streams, rate_hz, signed))
    least = minimum_budget(vehicle_sensor, signed)
    if budget < least:
        raise ValueError(f"{budget:g} B/s per aircraft cannot carry one position report and one "
                         f"turn command a second; at least {least:.0f} B/s can (0: no budget)")
    usable = HEADROOM * budget
    status = STATUS_HZ if budget >= LEAN_BELOW else LEAN_STATUS_HZ
    fixed = _cost(_lean(0.0, 0.0, status, vehicle_sensor), 0.0, signed)
    per_tick = _cost(_lean(1.0, 0.0, 0.0, vehicle_sensor), 1.0, signed) - _cost(
        _lean(0.0, 0.0, 0.0, vehicle_sensor), 0.0, signed)
    # At least MIN_TICK_HZ: the budget is no less than minimum_budget, and status runs lean
    # below LEAN_BELOW, well above that minimum.
    tick = min(rate_hz, (usable - fixed) / per_tick)
    spare = usable - _cost(_lean(tick, 0.0, status, vehicle_sensor), tick, signed)
    attitude = min(tick, spare / frame_bytes("ATTITUDE", signed))
    attitude = attitude if attitude >= MIN_ATTITUDE_HZ else 0.0
    streams = _lean(tick, attitude, status, vehicle_sensor)
    return LinkPlan(float(budget), rate_hz, rate_hz, streams, _cost(streams, tick, signed),
                    command_hz=tick)
