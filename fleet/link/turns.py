"""Turn commands as a capability over a link: each vehicle's turn rate as a SET_ATTITUDE_TARGET,
sent at a control tick when its pacing (fleet.link.pacing) says it is due: every tick without a
link budget; under one, when the bank changed enough, as often as the budget allows, and at least
every second.

`Turns(link, config)` speaks through the link's public routes and `transmit`. The loop runs over
the vehicles due at every tick, so the packets are framed by hand (`fleet.link.codec.frame`), the
same bytes as pymavlink's pack at a third of its cost. `commanded_omega` decodes what went on the
wire (float32 quaternions) into the turn rate the aircraft flies, for the prediction between
reports and for replay alike.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet import angles
from fleet.errors import LinkError
from fleet.link import geo
from fleet.link.pacing import TurnPacing
from fleet.link.snapshot import best_speeds
from fleet.link.state import VehicleState

MASK_ARDUPILOT = 198  # ArduPlane: roll from q only (see Turns.send)
MASK_RATE = 195  # body_yaw_rate only, attitude ignored
# Both masks set ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE, so the autopilot ignores `thrust`:
# the station marks there, for its own telemetry log, a vehicle flying back into the formation
# rather than in the swarm's sums (replay tells the two apart by it).
REJOINING_MARK = 1.0
PROFILES = ("ardupilot", "rate")
_SAT = mavlink.MAVLink_set_attitude_target_message


@dataclass(frozen=True)
class TurnConfig:
    """How turn rates become commands.

    profile: "ardupilot" (a forced bank) or "rate" (a body yaw rate), see Turns.send.
    roll_limit: radians, the bank clamp of the "ardupilot" profile (ROLL_LIMIT_DEG).
    cruise_speed: m/s, the airspeed planned with for a vehicle that reports no speed yet.
    """

    profile: str = "ardupilot"
    roll_limit: float = math.radians(45.0)
    cruise_speed: float = 0.0

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise LinkError(f"unknown turn profile {self.profile!r} (use 'ardupilot' or 'rate')")


def commanded_omega(masks, qw, qx, yaw_rates, speeds) -> np.ndarray:
    """The CCW turn rates omega (N,) rad/s that N SET_ATTITUDE_TARGET commands ask for, from
    their type_mask (N,), q's w and x (N,) and body_yaw_rate (N,) as on the wire (float32).

    type_mask 198 ("ardupilot"): bank phi from q, omega = -g tan(phi) / V with V = `speeds` (N,)
    m/s, the airspeeds the station planned with (NaN where unknown). Otherwise ("rate"):
    omega = -body_yaw_rate.
    """
    f32 = np.float32
    masks = np.asarray(masks)
    speeds = np.asarray(speeds, dtype=float)
    bank = masks == MASK_ARDUPILOT
    omega = geo.yaw_rate_to_omega(np.asarray(yaw_rates, dtype=f32).astype(float))
    if bank.any():
        w = np.asarray(qw, dtype=f32).astype(float)[bank]
        x = np.asarray(qx, dtype=f32).astype(float)[bank]
        zero = np.zeros(len(w))
        roll, _, _ = geo.quaternion_to_euler(np.column_stack((w, x, zero, zero)))
        v = np.where(speeds[bank] > 0.0, speeds[bank], np.nan)
        omega[bank] = geo.yaw_rate_to_omega(angles.yaw_rate_for_bank(roll, v))
    return omega


@dataclass(frozen=True)
class TurnCommands:
    """One tick's turn commands, as they would go on the wire, and which are due.

    out: (N,) bank (rad, "ardupilot") or NED yaw rate (rad/s, "rate") of every vehicle.
    mask: the type_mask.  qw, qx, yaw_rates, marks: (N,) the fields of each.  due: (N,) bool,
    those the pacing sends now.
    """

    out: np.ndarray
    mask: int
    qw: np.ndarray
    qx: np.ndarray
    yaw_rates: np.ndarray
    marks: np.ndarray
    due: np.ndarray


def paced(config: TurnConfig, pacing: TurnPacing, ids: np.ndarray, omega, speeds, rejoining,
          now: float) -> TurnCommands:
    """The commands that turn vehicles `ids` (N,) at omega (N,) rad/s CCW (see Turns.send for
    the profiles, `speeds` and `rejoining`) at link-clock time `now`, and those due by
    `pacing`, which records them as sent with the turn rate they command (commanded_omega).
    No I/O: a replay's recompute paces its own commands with it."""
    ids = np.asarray(ids, dtype=int).reshape(-1)
    n = len(ids)
    r = geo.omega_to_yaw_rate(np.broadcast_to(np.asarray(omega, dtype=float), (n,)))
    if config.profile == "ardupilot":
        speeds = np.asarray(speeds, dtype=float).reshape(n)
        speeds = np.where(speeds > 0, speeds, config.cruise_speed)
        out = angles.bank_for_yaw_rate(r, speeds, config.roll_limit)
        qw, qx = geo.roll_quaternion(out)
        mask, yaw_rates = MASK_ARDUPILOT, np.zeros(n)
    else:
        out = np.asarray(r, dtype=float)
        speeds = np.full(n, np.nan)
        qw, qx = np.ones(n), np.zeros(n)
        mask, yaw_rates = MASK_RATE, out
    marks = np.zeros(n) if rejoining is None else np.where(
        np.asarray(rejoining, dtype=bool), REJOINING_MARK, 0.0)
    due = pacing.due(ids, out, marks, now)
    k = np.flatnonzero(due)
    if len(k):
        flown = commanded_omega(np.full(len(k), mask), qw[k], qx[k], yaw_rates[k], speeds[k])
        pacing.sent(ids[k], out[k], marks[k], flown, now)
    return TurnCommands(np.asarray(out, dtype=float), mask, qw, qx, yaw_rates, marks, due)


class Turns:
    """Streams turn-rate commands to the vehicles on `link`, as `config` says, paced by `pacing`
    (default: every vehicle at every call).

    Attributes:
        pacing: the last command of each vehicle and when the next is due.
        sent: (N,) bool, which of the last call's vehicles were sent a command.
    """

    def __init__(self, link, config: TurnConfig, pacing: TurnPacing | None = None) -> None:
        self.link = link
        self.config = config
        self.pacing = pacing if pacing is not None else TurnPacing()
        self.sent = np.zeros(0, dtype=bool)

    def send(self, ids: Sequence[int], omega, speeds=None, t: float | None = None,
             rejoining=None) -> np.ndarray:
        """Command counter-clockwise turn rates omega (N,) rad/s to vehicles ids (N,).

        `t` (mission-clock seconds, default now) stamps the messages' time_boot_ms: the
        station passes its tick's time, so a replay can put each burst on the tick it came from.
        No ACK exists for these; stream them well inside the autopilot's 3 s time-out.

        profile "ardupilot": the coordinated-turn bank phi = atan(r*V/g), r = -omega, clipped
        to +-roll_limit, sent as SET_ATTITUDE_TARGET with type_mask 198 and q = (phi, 0, 0).
        ArduPlane (GUIDED only) inverts the mask and, as the roll-rate bit is clear, takes the
        roll from q: a forced bank. V is `speeds` (N,) m/s, else each vehicle's airspeed
        estimate; where neither is known (<= 0), the configured cruise speed.
        profile "rate": body_yaw_rate = r with type_mask 195 (attitude ignored); PX4-style,
        never for ArduPlane, which would take yaw from q.
        `rejoining` (N,) bool marks the vehicles flying back into the formation (REJOINING_MARK
        in the ignored thrust field). Only the vehicles the pacing finds due are sent (`sent`).

        Returns:
            (N,) the bank angles (rad) for "ardupilot", the yaw rates (rad/s) for "rate", of
            every vehicle, sent or held.
        """
        cfg, states = self.config, self.link.states
        ids = np.asarray(ids, dtype=int).reshape(-1)
        now = self.link.clock.now() if t is None else t
        if cfg.profile == "ardupilot" and speeds is None:
            speeds = best_speeds([states.get(int(i)) or VehicleState(int(i)) for i in ids])
        c = paced(cfg, self.pacing, ids, omega, speeds, rejoining, now)
        self.sent = c.due
        k = np.flatnonzero(c.due)
        if len(k):
            self._transmit(ids[k].tolist(), int(now * 1000) & 0xFFFFFFFF, c.mask,
                           c.qw[k].tolist(), c.qx[k].tolist(), c.yaw_rates[k].tolist(),
                           c.marks[k].tolist())
        return c.out

    def _transmit(self, ids, t_ms: int, mask: int, qw, qx, yaw_rates, marks) -> None:
        # Packed by hand, the same bytes as pymavlink's pack at a third of its cost: this loop
        # runs over every vehicle at every control tick. The burst shares one tlog stamp.
        link, states = self.link, self.link.states
        stamp = time.time()
        pack = _SAT.unpacker.pack
        for sysid, w, x, yr, mark in zip(ids, qw, qx, yaw_rates, marks, strict=True):
            route = link.route(sysid)
            if route is None:
                continue
            ep = route.endpoint
            s = states.get(sysid)
            comp = s.component if s is not None else 1
            target = sysid - ep.id_offset  # its system id on its network (fleet.link.network)
            if ep.signs:  # a signed packet is pymavlink's to pack
                data = _SAT(t_ms, target, comp, mask, [w, x, 0.0, 0.0], 0.0, 0.0, yr, mark
                            ).pack(ep.packer)
            else:
                data = ep.encode(_SAT, pack(t_ms, w, x, 0.0, 0.0, 0.0, 0.0, yr, mark, target,
                                            comp, mask))
            link.transmit(route, data, stamp, sysid)
