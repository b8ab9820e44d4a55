"""The fakes' ENU <-> geodetic conversion is the documented equirectangular one, and invertible."""

from __future__ import annotations

import math

import numpy as np

from fakes.geodesy import EARTH_RADIUS_M, enu_to_geodetic, geodetic_to_enu

HOME = (-35.363261, 149.165230, 584.0)


def test_one_kilometre_north_and_east_match_the_flat_earth_formula():
    lat, lon, alt = enu_to_geodetic(1000.0, 1000.0, 50.0, HOME)
    assert math.isclose(lat - HOME[0], math.degrees(1000.0 / EARTH_RADIUS_M), rel_tol=1e-9)
    scale = EARTH_RADIUS_M * math.cos(math.radians(HOME[0]))
    assert math.isclose(lon - HOME[1], math.degrees(1000.0 / scale), rel_tol=1e-9)
    assert math.isclose(alt, 634.0)


def test_round_trip_recovers_enu_to_a_micrometre():
    rng = np.random.default_rng(1)
    e, n, u = rng.uniform(-5000, 5000, (3, 100))
    back = geodetic_to_enu(*enu_to_geodetic(e, n, u, HOME), HOME)
    np.testing.assert_allclose(np.stack(back), np.stack([e, n, u]), atol=1e-6)
