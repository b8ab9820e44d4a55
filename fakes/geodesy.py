"""The one conversion between the fakes' local ENU frame and the geodetic positions they report.

A local flat-earth (equirectangular) projection around home on a sphere of the WGS84 equatorial
radius. It is exact in the sense that matters here: a station that inverts it with the same
formula recovers the simulated ENU state to floating-point precision (before the degE7 rounding
of GLOBAL_POSITION_INT, about 1 cm).
"""

from __future__ import annotations

import math

import numpy as np

EARTH_RADIUS_M = 6378137.0


def enu_to_geodetic(east, north, up, home):
    """ENU metres around home -> (lat deg, lon deg, alt metres MSL).

    lat = lat0 + north / R, lon = lon0 + east / (R cos lat0), alt = alt0 + up, with R = 6378137 m
    and lat0 the latitude of home. Works on floats or numpy arrays alike.

    Args:
        east, north, up: metres East, North and above home.
        home: (lat0 degrees, lon0 degrees, alt0 metres MSL).
    """
    lat0, lon0, alt0 = home
    lat = lat0 + np.degrees(np.asarray(north) / EARTH_RADIUS_M)
    lon = lon0 + np.degrees(np.asarray(east) / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    return lat, lon, alt0 + np.asarray(up)


def geodetic_to_enu(lat, lon, alt, home):
    """Inverse of enu_to_geodetic: (lat deg, lon deg, alt m MSL) -> (east, north, up) metres."""
    lat0, lon0, alt0 = home
    north = np.radians(np.asarray(lat) - lat0) * EARTH_RADIUS_M
    east = np.radians(np.asarray(lon) - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    return east, north, np.asarray(alt) - alt0
