"""Turn commands as a capability over a link: every vehicle's turn rate as one
SET_ATTITUDE_TARGET per control tick.

`Turns(link, config)` speaks through the link's public routes and `transmit`. The loop runs over
every vehicle at every tick, so the packets are framed by hand (`fleet.link.codec.frame`), the
same bytes as pymavlink's pack at a third of its cost.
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
from fleet.link.state import VehicleState, best_speeds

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


class Turns:
    """Streams turn-rate commands to the vehicles on `link`, as `config` says."""

    def __init__(self, link, config: TurnConfig) -> None:
        self.link = link
        self.config = config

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
        in the ignored thrust field).

        Returns:
            (N,) the bank angles sent (rad) for "ardupilot", the yaw rates (rad/s) for "rate".
        """
        cfg, states = self.config, self.link.states
        ids = [int(i) for i in ids]
        n = len(ids)
        r = geo.omega_to_yaw_rate(np.broadcast_to(np.asarray(omega, dtype=float), (n,)))
        t_ms = int((self.link.clock.now() if t is None else t) * 1000) & 0xFFFFFFFF
        if cfg.profile == "ardupilot":
            if speeds is None:
                speeds = best_speeds([states.get(i) or VehicleState(i) for i in ids])
            speeds = np.asarray(speeds, dtype=float)
            speeds = np.where(speeds > 0, speeds, cfg.cruise_speed)
            out = angles.bank_for_yaw_rate(r, speeds, cfg.roll_limit)
            qw, qx = (c.tolist() for c in geo.roll_quaternion(out))
            mask, yaw_rates = MASK_ARDUPILOT, [0.0] * n
        else:
            out = r
            qw, qx = [1.0] * n, [0.0] * n
            mask, yaw_rates = MASK_RATE, r.tolist()
        marks = [0.0] * n if rejoining is None else [REJOINING_MARK if r else 0.0
                                                     for r in np.asarray(rejoining).tolist()]
        self._transmit(ids, t_ms, mask, qw, qx, yaw_rates, marks)
        return np.asarray(out, dtype=float)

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
