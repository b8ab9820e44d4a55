"""State and physics of N fixed-wing aircraft, vectorised over the fleet.

Each step of `Fleet.step` is a handful of numpy operations over all vehicles: the bank each
vehicle wants (from its mode: forced roll, loiter, heading hold, wings level), a first-order lag
of the bank toward it, the coordinated-turn heading rate psi_dot = g tan(phi) / V, constant
airspeed plus wind, and altitude moving toward its target at a bounded climb or sink rate.

Frames: east/north/alt are metres ENU around home; psi is the NED yaw, radians clockwise from
North, in [0, 2 pi); phi is the bank, radians, positive right wing down (a right turn).
"""

from __future__ import annotations

import math

import numpy as np

from fakes import params as P
from fakes import wind as W

G = 9.80665

MANUAL, CIRCLE, FBWA, AUTO, RTL, LOITER, TAKEOFF, GUIDED = 0, 1, 5, 10, 11, 12, 13, 15
MODE_NAMES = {
    MANUAL: "MANUAL", CIRCLE: "CIRCLE", FBWA: "FBWA", AUTO: "AUTO", RTL: "RTL",
    LOITER: "LOITER", TAKEOFF: "TAKEOFF", GUIDED: "GUIDED",
}

# ArduPlane holds an external roll (or rate) demand for 3 s after the last SET_ATTITUDE_TARGET.
FORCED_TIMEOUT_S = 3.0
# Heading hold in GUIDED (MAV_CMD_GUIDED_CHANGE_HEADING): bank per radian of heading error,
# ArduPlane's GUIDED_P default of 5000 centidegrees per radian.
HEADING_P = math.radians(50.0)
# Loiter guidance: how sharply the course bends toward the circle, and the heading-error gain
# in rad/s of turn rate per rad of course error.
LOITER_K = 1.5
LOITER_GAIN = 0.8


def wrap_pi(a):
    """Angle(s) wrapped into [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


class Fleet:
    """All the aircraft: state arrays of shape (N,) plus the (N, K) parameter array.

    Attributes (all (N,) arrays unless stated):
        east, north, alt: metres ENU around home (alt above home).
        psi: NED yaw, radians clockwise from North.  phi: bank, radians.
        psi_dot, phi_dot, climb: rad/s, rad/s, m/s up (the last step's rates).
        mode: Plane mode number.  armed, airborne: bool.
        centre_e, centre_n: loiter centre (guided point in GUIDED), metres ENU.
        radius: loiter radius override, metres (0: use WP_LOITER_RAD).  ccw: loiter direction.
        alt_target: metres above home.  alt_rate: m/s cap on the vertical rate (inf: TECS limits).
        forced_roll, forced_until: roll demand (rad) and the sim time it lapses (s).
        rate_cmd: yaw-rate demand of the rate profile, rad/s NED.
        heading_target: rad (NaN: none); heading_cog: bool; heading_bank: rad bank limit.
        speed_override: m/s (NaN: AIRSPEED_CRUISE).  climbing_out: TAKEOFF climb in progress.
        params: (N, K) parameter values, columns as fakes.params.NAMES.
    """

    def __init__(self, east, north, alt, psi, *, airborne: bool, roll_tau: float = 0.3,
                 wind=(0.0, 0.0), profile: str = "ardupilot", params: np.ndarray | None = None,
                 gust: float = 0.0, gust_tau: float = W.GUST_TAU_S, wind_turn: float = 0.0,
                 seed: int = 0):
        """Aircraft at the given ENU metres, altitudes above home and headings (radians NED).

        Airborne aircraft start armed in LOITER around their start point; others start disarmed
        on the ground in MANUAL. roll_tau is the bank time constant in seconds (0: ideal).
        wind (east, north) m/s and gust (m/s, each component's standard deviation) set every
        vehicle's SIM_WIND_SPD, SIM_WIND_DIR and SIM_WIND_TURB; gust_tau (s) and wind_turn
        (degrees a second) shape them (fakes.wind).
        """
        self.n = n = len(east)
        self.east = np.asarray(east, dtype=float).copy()
        self.north = np.asarray(north, dtype=float).copy()
        self.alt = np.asarray(alt, dtype=float).copy() if airborne else np.zeros(n)
        self.psi = np.mod(np.asarray(psi, dtype=float), 2 * math.pi)
        self.phi = np.zeros(n)
        self.psi_dot = np.zeros(n)
        self.phi_dot = np.zeros(n)
        self.climb = np.zeros(n)
        self.params = P.default_array(n) if params is None else params
        self.mode = np.full(n, LOITER if airborne else MANUAL, dtype=int)
        self.armed = np.full(n, airborne)
        self.airborne = np.full(n, airborne)
        self.centre_e = self.east.copy()
        self.centre_n = self.north.copy()
        self.radius = np.zeros(n)
        self.ccw = np.zeros(n, dtype=bool)
        self.alt_target = self.alt.copy()
        self.alt_rate = np.full(n, np.inf)
        self.forced_roll = np.zeros(n)
        self.forced_until = np.full(n, -np.inf)
        self.rate_cmd = np.zeros(n)
        self.heading_target = np.full(n, np.nan)
        self.heading_cog = np.zeros(n, dtype=bool)
        self.heading_bank = np.zeros(n)
        self.speed_override = np.full(n, np.nan)
        self.climbing_out = np.zeros(n, dtype=bool)
        self.roll_tau = float(roll_tau)
        speed, direction = W.from_vector(*wind)
        self.params[:, P.INDEX["SIM_WIND_SPD"]] = speed
        self.params[:, P.INDEX["SIM_WIND_DIR"]] = direction
        self.params[:, P.INDEX["SIM_WIND_TURB"]] = gust
        self.wind = W.Wind(n, turn_rate=wind_turn, tau=gust_tau, seed=seed)
        self.wind.update(self.params, self.airborne, 0.0)
        self.rate_profile = profile == "rate"
        self.t = 0.0

    def param(self, name: str) -> np.ndarray:
        """(N,) column of one parameter."""
        return self.params[:, P.INDEX[name]]

    def airspeed(self) -> np.ndarray:
        """(N,) airspeed in m/s: AIRSPEED_CRUISE unless a GUIDED speed change overrides it."""
        cruise = self.param("AIRSPEED_CRUISE")
        use = ~np.isnan(self.speed_override) & (self.mode == GUIDED)
        v = np.where(use, self.speed_override, cruise)
        return np.where(self.airborne, np.maximum(v, 1.0), 0.0)

    def ground_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """(N,) east and north ground velocity, m/s (zero on the ground)."""
        v = self.airspeed()
        ve = np.where(self.airborne, v * np.sin(self.psi) + self.wind.east, 0.0)
        vn = np.where(self.airborne, v * np.cos(self.psi) + self.wind.north, 0.0)
        return ve, vn

    def set_mode(self, i: int, mode: int) -> bool:
        """Switch vehicle i to a Plane mode number as ArduPlane does; False if unknown."""
        if mode not in MODE_NAMES:
            return False
        if mode == self.mode[i]:
            return True
        self.mode[i] = mode
        self.heading_target[i] = np.nan
        self.speed_override[i] = np.nan
        self.alt_rate[i] = np.inf
        self.radius[i] = 0.0
        self.climbing_out[i] = False
        self.ccw[i] = self.param("WP_LOITER_RAD")[i] < 0
        if mode == RTL:
            self.centre_e[i] = self.centre_n[i] = 0.0
            self.radius[i] = abs(self.param("RTL_RADIUS")[i])
            self.alt_target[i] = self.param("RTL_ALTITUDE")[i]
        elif mode in (LOITER, AUTO, GUIDED, TAKEOFF, CIRCLE, FBWA, MANUAL):
            self.centre_e[i], self.centre_n[i] = self.east[i], self.north[i]
            self.alt_target[i] = self.alt[i]
        self._maybe_take_off(i)
        return True

    def set_armed(self, i: int, armed: bool) -> None:
        """Arm or disarm vehicle i (an armed aircraft in TAKEOFF on the ground starts its climb)."""
        self.armed[i] = armed
        self._maybe_take_off(i)

    def _maybe_take_off(self, i: int) -> None:
        if self.mode[i] == TAKEOFF and self.armed[i] and not self.airborne[i]:
            self.airborne[i] = True
            self.climbing_out[i] = True
            self.alt_target[i] = self.param("TKOFF_ALT")[i]

    def guided_point(self, i: int, east: float, north: float, alt: float | None,
                     radius: float = 0.0, ccw: bool | None = None) -> None:
        """Set vehicle i's guided loiter point (metres ENU), altitude above home and radius."""
        self.centre_e[i], self.centre_n[i] = east, north
        if alt is not None:
            self.alt_target[i] = alt
        if radius > 0:
            self.radius[i] = radius
        if ccw is not None:
            self.ccw[i] = ccw
        self.heading_target[i] = np.nan

    def step(self, dt: float) -> None:
        """Advance every aircraft by dt seconds of simulation time: bank toward the mode's
        command (with the roll lag), turn at g tan(phi) / V, move with the wind, climb."""
        t = self.t
        fly = self.airborne
        self.wind.update(self.params, fly, dt)
        v_safe = np.maximum(self.airspeed(), 1.0)
        lim = np.radians(np.clip(self.param("ROLL_LIMIT_DEG"), 0.0, 89.0))
        guided = self.mode == GUIDED
        forced = guided & (t < self.forced_until)
        heading = guided & ~forced & ~np.isnan(self.heading_target)
        level = np.isin(self.mode, (MANUAL, FBWA)) | self.climbing_out
        circle = self.mode == CIRCLE
        ve, vn = self.ground_velocity()
        course = np.arctan2(ve, vn)
        phi_cmd = np.select(
            [forced, heading, level, circle],
            [self.forced_roll, self._heading_bank(lim, course), 0.0, lim / 3.0],
            default=self._loiter_bank(v_safe, course, np.maximum(np.hypot(ve, vn), 0.1)),
        )
        phi_cmd = np.clip(phi_cmd, -lim, lim)

        if self.roll_tau > 0:
            phi_new = self.phi + (phi_cmd - self.phi) * (1.0 - math.exp(-dt / self.roll_tau))
        else:
            phi_new = phi_cmd
        psi_dot = G * np.tan(phi_new) / v_safe
        if self.rate_profile:
            rate = forced
            psi_dot = np.where(rate, self.rate_cmd, psi_dot)
            phi_new = np.where(rate, np.arctan(self.rate_cmd * v_safe / G), phi_new)
        phi_new = np.where(fly, phi_new, 0.0)
        psi_dot = np.where(fly, psi_dot, 0.0)
        self.phi_dot = (phi_new - self.phi) / dt
        self.phi = phi_new
        self.psi_dot = psi_dot
        self.psi = np.mod(self.psi + psi_dot * dt, 2 * math.pi)

        ve, vn = self.ground_velocity()
        self.east += ve * dt
        self.north += vn * dt
        self._climb(dt)
        self.t = t + dt

    def _loiter_bank(self, v_safe: np.ndarray, course: np.ndarray, vg: np.ndarray) -> np.ndarray:
        """Bank of the loiter: a course field that points at the centre far out, along the
        circle near it. v_safe airspeed and vg ground speed m/s, course rad from North."""
        radius = np.where(self.radius > 0, self.radius, np.abs(self.param("WP_LOITER_RAD")))
        radius = np.maximum(radius, 1.0)
        sense = np.where(self.ccw, -1.0, 1.0)
        pe, pn = self.east - self.centre_e, self.north - self.centre_n
        rho = np.hypot(pe, pn)
        theta = np.arctan2(pe, pn)
        err_r = (rho - radius) / radius
        course_d = theta + sense * (math.pi / 2 + np.arctan(LOITER_K * err_r))
        rate_d = LOITER_GAIN * wrap_pi(course_d - course) + sense * vg / radius * np.exp(-err_r**2)
        return np.arctan(rate_d * v_safe / G)

    def _heading_bank(self, lim: np.ndarray, course: np.ndarray) -> np.ndarray:
        """Bank of the heading hold (GUIDED_CHANGE_HEADING), on yaw or on course over ground
        (`course`, rad from North), within the roll limit `lim` rad."""
        current = np.where(self.heading_cog, course, self.psi)
        herr = wrap_pi(self.heading_target - current)
        bank_h = np.minimum(self.heading_bank, lim)
        return np.clip(HEADING_P * np.nan_to_num(herr), -bank_h, bank_h)

    def _climb(self, dt: float) -> None:
        """Climb or sink toward the altitude target at the TECS limits; a finished take-off
        climb loiters where it ended."""
        up = np.minimum(self.param("TECS_CLMB_MAX"), self.alt_rate)
        down = np.minimum(self.param("TECS_SINK_MAX"), self.alt_rate)
        dz = np.clip(self.alt_target - self.alt, -down * dt, up * dt)
        dz = np.where(self.airborne, dz, 0.0)
        self.alt += dz
        self.climb = dz / dt
        done = self.climbing_out & (self.alt >= self.alt_target - 0.5)
        if done.any():
            self.climbing_out &= ~done
            self.centre_e = np.where(done, self.east, self.centre_e)
            self.centre_n = np.where(done, self.north, self.centre_n)
