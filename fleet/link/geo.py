"""Frames and angles: the one place that converts between MAVLink's and the paper's conventions.

Local frame: East-North-Up metres about a mission origin (latitude, longitude). The conversion
is a local equirectangular projection on a sphere of the WGS84 equatorial radius, exact enough
over the few kilometres a swarm covers (and the fake autopilot uses the same one):

    east  = R * (lon - lon0) * cos(lat0)
    north = R * (lat - lat0)                      (angles in radians, R = 6378137 m)

Angles: MAVLink gives NED yaw psi, clockwise from North; the paper's heading alpha is
counter-clockwise from East, so alpha = pi/2 - psi. A counter-clockwise turn rate omega is the
NED yaw rate r = -omega. A coordinated turn at yaw rate r and airspeed V banks phi = atan(r*V/g):
a left turn (omega > 0) is a negative yaw rate and a negative (left wing down) bank.

Every function takes numpy arrays (any leading shape) or floats.
"""

from __future__ import annotations

import numpy as np

EARTH_RADIUS = 6378137.0
"""metres, WGS84 equatorial radius."""

GRAVITY = 9.80665
"""m/s^2, standard gravity (ArduPilot's GRAVITY_MSS)."""


def wrap_pi(angle):
    """Wrap radians into (-pi, pi]."""
    a = np.asarray(angle, dtype=float)
    wrapped = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    return wrapped if wrapped.ndim else float(wrapped)


def geodetic_to_enu(lat_deg, lon_deg, origin):
    """Latitude/longitude (degrees) to ENU (..., 2) metres about origin = (lat0, lon0) degrees."""
    lat0, lon0 = np.radians(origin[0]), np.radians(origin[1])
    east = EARTH_RADIUS * (np.radians(lon_deg) - lon0) * np.cos(lat0)
    north = EARTH_RADIUS * (np.radians(lat_deg) - lat0)
    return np.stack(np.broadcast_arrays(east, north), axis=-1)


def enu_to_geodetic(enu, origin):
    """Local ENU (..., 2) metres about origin = (lat0, lon0) degrees to (lat, lon) degrees."""
    enu = np.asarray(enu, dtype=float)
    lat0 = np.radians(origin[0])
    lat = origin[0] + np.degrees(enu[..., 1] / EARTH_RADIUS)
    lon = origin[1] + np.degrees(enu[..., 0] / (EARTH_RADIUS * np.cos(lat0)))
    return lat, lon


def ned_to_enu(north, east):
    """NED horizontal components (north, east) to ENU (..., 2) (east, north)."""
    return np.stack(np.broadcast_arrays(east, north), axis=-1).astype(float)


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


def bank_for_yaw_rate(r, speed, roll_limit):
    """Bank angle phi = atan(r*V/g) (rad) of a coordinated turn, clipped to +-roll_limit (rad).

    r: NED yaw rate, rad/s; speed: airspeed V, m/s (negative treated as 0).
    """
    v = np.maximum(np.asarray(speed, dtype=float), 0.0)
    phi = np.arctan(np.asarray(r, dtype=float) * v / GRAVITY)
    return np.clip(phi, -roll_limit, roll_limit)


def yaw_rate_for_bank(phi, speed):
    """NED yaw rate r = g*tan(phi)/V (rad/s) of a coordinated turn at bank phi (rad), V m/s > 0."""
    return GRAVITY * np.tan(np.asarray(phi, dtype=float)) / np.asarray(speed, dtype=float)


def roll_quaternion(roll):
    """(w, x) of the quaternion of a pure roll (rad), each (...): euler_to_quaternion(roll, 0, 0)
    is (w, x, 0, 0), bit for bit, and this skips its general product (every vehicle, every
    control tick)."""
    roll = np.asarray(roll, float)
    return np.cos(roll / 2), np.sin(roll / 2)


def euler_to_quaternion(roll, pitch, yaw):
    """ZYX Euler angles (rad) to quaternions (..., 4) ordered (w, x, y, z) as MAVLink."""
    roll, pitch, yaw = np.broadcast_arrays(
        np.asarray(roll, float), np.asarray(pitch, float), np.asarray(yaw, float)
    )
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )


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

    Same projection as `geodetic_to_enu`, with the constants precomputed for per-packet use.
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
