"""Frames and angles: the one place that converts between MAVLink's and the paper's conventions.

Local frame: East-North-Up metres about a mission origin (latitude, longitude). The conversion
is a local equirectangular projection on a sphere of the WGS84 equatorial radius, exact enough
over the few kilometres a swarm covers (and the fake autopilot uses the same one):

    east  = R * (lon - lon0) * cos(lat0)
    north = R * (lat - lat0)                      (angles in radians, R = 6378137 m)

Angles: MAVLink gives NED yaw psi, clockwise from North; the paper's heading alpha is
counter-clockwise from East, so alpha = pi/2 - psi. A counter-clockwise turn rate omega is the
NED yaw rate r = -omega; a left turn (omega > 0) banks left wing down (see fleet.angles for the
coordinated turn itself).

Every function takes numpy arrays (any leading shape) or floats.
"""

from __future__ import annotations

import numpy as np

from fleet.angles import wrap_pi

EARTH_RADIUS = 6378137.0
"""metres, WGS84 equatorial radius."""


def yaw_to_alpha(psi):
    """NED yaw psi (rad, clockwise from North) to the paper's heading alpha in (-pi, pi]."""
    return wrap_pi(np.pi / 2.0 - np.asarray(psi, dtype=float))


def alpha_to_yaw(alpha):
    """The paper's heading alpha (rad, CCW from East) to NED yaw psi in (-pi, pi]."""
    return wrap_pi(np.pi / 2.0 - np.asarray(alpha, dtype=float))


def omega_to_yaw_rate(omega):
    """Counter-clockwise turn rate omega (rad/s) to NED yaw rate r = -omega (rad/s)."""
    return -np.asarray(omega, dtype=float)


def yaw_rate_to_omega(r):
    """NED yaw rate r (rad/s) to counter-clockwise turn rate omega = -r (rad/s)."""
    return -np.asarray(r, dtype=float)


def roll_quaternion(roll):
    """(w, x) of the quaternion (w, x, 0, 0) of a pure roll (rad), each (...): the ZYX Euler
    quaternion of (roll, 0, 0) without the general product (every vehicle, every control
    tick)."""
    roll = np.asarray(roll, float)
    return np.cos(roll / 2), np.sin(roll / 2)


def quaternion_to_euler(q):
    """Quaternions (..., 4) (w, x, y, z) to (roll, pitch, yaw) radians, ZYX convention."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


class LocalFrame:
    """The mission's ENU frame about origin (lat0, lon0) degrees; floats or arrays alike.

    The projection of the module docstring, with its constants precomputed for per-packet use.
    """

    def __init__(self, lat0: float, lon0: float) -> None:
        self.origin = (float(lat0), float(lon0))
        self._k_north = EARTH_RADIUS * np.pi / 180.0
        self._k_east = self._k_north * float(np.cos(np.radians(lat0)))

    def to_enu(self, lat_deg, lon_deg):
        """(lat, lon) degrees to (east, north) metres."""
        return (lon_deg - self.origin[1]) * self._k_east, (lat_deg - self.origin[0]) * self._k_north

    def to_geodetic(self, east, north):
        """(east, north) metres to (lat, lon) degrees."""
        return self.origin[0] + north / self._k_north, self.origin[1] + east / self._k_east
