"""Angles and the coordinated turn: the formulas the law, the link and replay share.

- One wrapper of angles into (-pi, pi] (`wrap_pi`): the paper's heading error delta_i, the
  link's conversion of NED yaw to the paper's heading, and everything else call it.
- A coordinated turn at bank phi and airspeed V turns at the NED yaw rate r = g tan(phi) / V
  (`yaw_rate_for_bank`); the bank that flies a yaw rate r is phi = atan(r V / g), clipped to the
  roll limit (`bank_for_yaw_rate`). The turn-rate limit of an aircraft with roll limit phi_max is
  yaw_rate_for_bank(phi_max, V).

Every function takes numpy arrays (any shape) or floats; radians, m/s, rad/s.
"""

from __future__ import annotations

import numpy as np

GRAVITY = 9.80665
"""m/s^2, standard gravity (ArduPilot's GRAVITY_MSS)."""


def wrap_pi(angle):
    """Wrap radians into (-pi, pi]; angles already inside come back unchanged, bit for bit.
    A float for a float, an array for an array."""
    a = np.mod(np.asarray(angle, dtype=float) + np.pi, 2.0 * np.pi) - np.pi
    wrapped = np.where(a == -np.pi, np.pi, a)
    return wrapped if wrapped.ndim else float(wrapped)


def yaw_rate_for_bank(phi, speed):
    """NED yaw rate r = g tan(phi) / V (rad/s) of a coordinated turn at bank phi (rad) and
    airspeed V > 0 (m/s)."""
    return GRAVITY * np.tan(np.asarray(phi, dtype=float)) / np.asarray(speed, dtype=float)


def bank_for_yaw_rate(r, speed, roll_limit):
    """Bank angle phi = atan(r V / g) (rad) of a coordinated turn, clipped to +-roll_limit (rad).

    r: NED yaw rate, rad/s; speed: airspeed V, m/s (negative treated as 0).
    """
    v = np.maximum(np.asarray(speed, dtype=float), 0.0)
    phi = np.arctan(np.asarray(r, dtype=float) * v / GRAVITY)
    return np.clip(phi, -roll_limit, roll_limit)
