"""Turn commands: every vehicle's turn rate as one SET_ATTITUDE_TARGET per control tick.

Mixed into Link (which provides the routes, states, clock, tlog and roll limit). The loop runs
over every vehicle at every tick, so the packets are framed by hand (`Endpoint.encode`), the
same bytes as pymavlink's pack at a third of its cost.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.errors import LinkError
from fleet.link import geo
from fleet.link.state import VehicleState, best_speeds

MASK_ARDUPILOT = 198  # ArduPlane: roll from q only (see send_turn_rates)
MASK_RATE = 195  # body_yaw_rate only, attitude ignored
_SAT = mavlink.MAVLink_set_attitude_target_message


class TurnCommands:
    """Mixed into Link, which provides _routes, states, clock, tlog and roll_limit."""

    def send_turn_rates(
        self,
        ids: Sequence[int],
        omega,
        profile: str = "ardupilot",
        speeds=None,
        t: float | None = None,
    ) -> np.ndarray:
        """Command counter-clockwise turn rates omega (N,) rad/s to vehicles ids (N,).

        `t` (mission-clock seconds, default now) stamps the messages' time_boot_ms: the
        station passes its tick's time, so a replay can put each burst on the tick it came from.

        No ACK exists for these; stream them well inside the autopilot's 3 s time-out.

        profile "ardupilot": the coordinated-turn bank phi = atan(r*V/g), r = -omega, clipped
        to +-roll_limit, sent as SET_ATTITUDE_TARGET with type_mask 198 and q = (phi, 0, 0).
        ArduPlane (GUIDED only) inverts the mask and, as the roll-rate bit is clear, takes the
        roll from q: a forced bank. V is `speeds` (N,) m/s, else each vehicle's airspeed.
        profile "rate": body_yaw_rate = r with type_mask 195 (attitude ignored); PX4-style,
        never for ArduPlane, which would take yaw from q.

        Returns:
            (N,) the bank angles sent (rad) for "ardupilot", the yaw rates (rad/s) for "rate".
        """
        ids = [int(i) for i in ids]
        r = geo.omega_to_yaw_rate(np.broadcast_to(np.asarray(omega, dtype=float), (len(ids),)))
        t_ms = int((self.clock.now() if t is None else t) * 1000) & 0xFFFFFFFF
        n = len(ids)
        if profile == "ardupilot":
            if speeds is None:
                speeds = best_speeds([self.states.get(i) or VehicleState(i) for i in ids])
            out = geo.bank_for_yaw_rate(r, np.asarray(speeds, dtype=float), self.roll_limit)
            qw, qx = (c.tolist() for c in geo.roll_quaternion(out))
            mask, yaw_rates = MASK_ARDUPILOT, [0.0] * n
        elif profile == "rate":
            out = r
            qw, qx = [1.0] * n, [0.0] * n
            mask, yaw_rates = MASK_RATE, r.tolist()
        else:
            raise LinkError(f"unknown turn profile {profile!r} (use 'ardupilot' or 'rate')")
        # Packed by hand (Endpoint.encode), the same bytes as pymavlink's pack at a third of
        # its cost: this loop runs over every vehicle at every control tick. The burst shares
        # one tlog stamp.
        tlog, routes, states = self.tlog, self._routes, self.states
        stamp = time.time()
        pack = _SAT.unpacker.pack
        for sysid, w, x, yr in zip(ids, qw, qx, yaw_rates, strict=True):
            route = routes.get(sysid)
            if route is None:
                continue
            ep, addr = route
            s = states.get(sysid)
            comp = s.component if s is not None else 1
            if ep.signs:  # a signed packet is pymavlink's to pack
                data = _SAT(t_ms, sysid, comp, mask, [w, x, 0.0, 0.0], 0.0, 0.0, yr, 0.0
                            ).pack(ep.packer)
            else:
                data = ep.encode(_SAT, pack(t_ms, w, x, 0.0, 0.0, 0.0, 0.0, yr, 0.0, sysid, comp,
                                            mask))
            if ep.send(data, addr) and tlog is not None:
                tlog.write(data, stamp)
        return np.asarray(out, dtype=float)
