"""The fakes' wind as SITL sets it: SIM_WIND_SPD/DIR/TURB per vehicle, gusts, a turning wind, and
ArduPlane's WIND message on the wire."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fakes_util import Client, fakes
from pymavlink import mavutil

from fakes import aircraft as A
from fakes import params as P
from fakes import wind as W

M = mavutil.mavlink


def fleet(n: int = 1, **kw) -> A.Fleet:
    return A.Fleet(np.zeros(n), np.zeros(n), np.full(n, 100.0), np.zeros(n), airborne=True,
                   roll_tau=0.0, **kw)


def test_the_wind_comes_from_sim_wind_dir_and_moves_the_aircraft_downwind():
    f = fleet(wind=(0.0, 0.0))
    f.params[0, P.INDEX["SIM_WIND_SPD"]] = 8.0
    f.params[0, P.INDEX["SIM_WIND_DIR"]] = 270.0  # from the West: blows toward the East
    f.step(0.01)  # a PARAM_SET takes effect at the next physics step
    ve, vn = f.ground_velocity()
    v = f.airspeed()[0]  # ground velocity = airspeed along the nose + wind
    assert ve[0] - v * math.sin(f.psi[0]) == pytest.approx(8.0, abs=1e-9)
    assert vn[0] - v * math.cos(f.psi[0]) == pytest.approx(0.0, abs=1e-9)
    direction, speed = W.wind_message(f.wind.east, f.wind.north)
    assert direction[0] == pytest.approx(-90.0, abs=1e-9)  # ArduPlane's atan2(-y, -x): 270 = -90
    assert speed[0] == pytest.approx(8.0, abs=1e-9)


def test_a_wind_vector_sets_the_parameters_as_sitl_names_them():
    f = fleet(wind=(-4.8, 6.4))  # toward the north-west: from the south-east
    assert f.param("SIM_WIND_SPD")[0] == pytest.approx(8.0)
    assert f.param("SIM_WIND_DIR")[0] == pytest.approx(math.degrees(math.atan2(4.8, -6.4)) % 360)
    assert (f.wind.east[0], f.wind.north[0]) == pytest.approx((-4.8, 6.4))


def test_gusts_have_the_documented_spread_and_time_constant():
    sigma, tau, dt = 2.0, 5.0, 0.05
    f = fleet(n=4000, gust=sigma, gust_tau=tau, seed=7)
    for _ in range(int(6 * tau / dt)):  # six time constants: the start at zero is forgotten
        f.step(dt)
    before = f.wind.gust.copy()
    assert np.std(before, axis=0) == pytest.approx([sigma, sigma], rel=0.05)
    assert np.mean(before, axis=0) == pytest.approx([0.0, 0.0], abs=0.1)
    for _ in range(int(tau / dt)):
        f.step(dt)
    after = f.wind.gust
    for k in range(2):  # autocorrelation exp(-lag / tau) at one time constant
        assert np.corrcoef(before[:, k], after[:, k])[0, 1] == pytest.approx(math.exp(-1), abs=0.04)
    assert np.std(after, axis=0) == pytest.approx([sigma, sigma], rel=0.05)


def test_no_gusts_on_the_ground_or_without_sim_wind_turb():
    f = fleet(n=2, gust=3.0)
    f.params[1, P.INDEX["SIM_WIND_TURB"]] = 0.0
    f.airborne[0] = False
    for _ in range(100):
        f.step(0.01)
    assert np.all(f.wind.gust == 0.0)


def test_a_turning_wind_veers_at_its_rate():
    f = fleet(wind=(0.0, -10.0), wind_turn=2.0)  # from the North, veering 2 deg/s
    for _ in range(4500):  # 45 s
        f.step(0.01)
    direction, speed = W.wind_message(f.wind.east, f.wind.north)
    assert direction[0] % 360 == pytest.approx(90.0, abs=0.1)  # now from the East
    assert speed[0] == pytest.approx(10.0)


@pytest.mark.e2e
def test_fakes_stream_wind_as_arduplane_and_take_sim_wind_by_param_set():
    with fakes("--wind=6,-8", vehicles=1, speedup=5) as (_, base):
        c = Client(base)
        c.interval(M.MAVLINK_MSG_ID_WIND, 5)
        wind = c.recv("WIND")
        assert wind is not None
        assert wind.speed == pytest.approx(10.0, abs=1e-3)  # from the north-west: -36.87 deg
        assert wind.direction == pytest.approx(math.degrees(math.atan2(-6.0, 8.0)), abs=1e-3)
        c.mav.param_set_send(1, 1, b"SIM_WIND_SPD", 3.0, M.MAV_PARAM_TYPE_REAL32)
        value = c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "SIM_WIND_SPD")
        assert value.param_value == pytest.approx(3.0)
        assert c.recv("WIND", cond=lambda m: abs(m.speed - 3.0) < 1e-3) is not None
        c.close()
