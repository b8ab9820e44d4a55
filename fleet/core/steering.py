"""Steering the ground track: the angle the law measures delta_i from, and the heading rate that
flies a wanted course rate (DESIGN.md, Wind).

In still air an aircraft's course over ground and its heading (where its nose points) are one
angle; in wind they differ by the crab angle, and the swarm, steered by heading, drifts sideways
with the wind. Steering by course ("course", the default) measures delta_i = angle(m_d, course)
with the course from the reported ground velocity, so omega_i = -k_gamma delta_i is a wanted
course rate chi_dot. The aircraft turns its heading, so the station asks for the heading rate
that gives it:

    psi_dot = chi_dot V_g / (V_a cos(psi - chi))

(V_g ground speed, V_a airspeed; from d/dt of V_g = V_a m(psi) + w with a steady wind w), and
the bank for that heading rate as under Turning. "heading" steers by the heading, as the paper's
unicycle in still air. Angles are the paper's (CCW from East, radians); pure numpy.

The course steered by is that of the aircraft's velocity through the air plus the swarm's
smoothed wind estimate (`made_good`), V_a m(psi) + w: in a steady wind the reported ground
velocity itself, but in gusts the course the aircraft makes good on average. The instantaneous
ground velocity swings with every gust (2 m/s across 13 m/s is 9 degrees), and a law steering
by it would chase them.
"""

from __future__ import annotations

import numpy as np

from fleet import angles

STEERS = ("course", "heading")
MIN_GROUND_SPEED = 1.0  # m/s: below it the course is noise, and the heading is used
MIN_COS_CRAB = 0.25  # the heading-rate factor's crab angle is held within acos of it (75 deg)


def made_good(headings: np.ndarray, airspeeds: np.ndarray, wind: np.ndarray | None,
              velocities: np.ndarray) -> np.ndarray:
    """(N, 2) m/s: the ground velocity each aircraft makes good, V_a (cos alpha, sin alpha) + w
    from its heading (N,) rad, airspeed (N,) m/s and the swarm's wind (2,) m/s; the reported
    ground velocity (N, 2) where the airspeed or the wind is not known."""
    airspeeds = np.asarray(airspeeds, dtype=float)
    if wind is None or not np.all(np.isfinite(wind)) or not len(headings):
        return velocities
    model = airspeeds[:, None] * np.column_stack((np.cos(headings), np.sin(headings))) + wind
    ok = (airspeeds > 0) & np.isfinite(headings)
    return np.where(ok[:, None], model, velocities)


def courses(velocities: np.ndarray) -> np.ndarray:
    """(N,) course over ground, radians CCW from East, of ground velocities (N, 2) m/s ENU."""
    return np.arctan2(velocities[:, 1], velocities[:, 0])


def _moving(velocities: np.ndarray) -> np.ndarray:
    return np.hypot(velocities[:, 0], velocities[:, 1]) >= MIN_GROUND_SPEED


def steered_angles(headings: np.ndarray, velocities: np.ndarray | None, steer: str
                   ) -> np.ndarray:
    """(N,) the angle delta_i is measured from: the course over ground under "course" (where
    the ground speed is at least MIN_GROUND_SPEED and known), else the heading (N,) rad."""
    if steer == "heading" or velocities is None or not len(headings):
        return headings
    ok = _moving(velocities) & np.all(np.isfinite(velocities), axis=1)
    return np.where(ok, courses(velocities), headings)


def heading_rates(omega: np.ndarray, headings: np.ndarray, velocities: np.ndarray | None,
                  airspeeds: np.ndarray, steer: str) -> np.ndarray:
    """(N,) heading rates rad/s (CCW) that fly the course rates `omega` (N,) under "course":
    omega V_g / (V_a cos(crab)), the crab angle's cosine held at least MIN_COS_CRAB; `omega`
    itself under "heading", or where the course was not steered by (see steered_angles) or the
    airspeed (N,) m/s is unknown."""
    omega = np.asarray(omega, dtype=float)
    if steer == "heading" or velocities is None or not len(omega):
        return omega
    ground = np.hypot(velocities[:, 0], velocities[:, 1])
    crab = angles.wrap_pi(headings - courses(velocities))
    cos_crab = np.maximum(np.cos(crab), MIN_COS_CRAB)
    airspeeds = np.asarray(airspeeds, dtype=float)
    ok = (ground >= MIN_GROUND_SPEED) & (airspeeds > 0) & np.isfinite(crab)
    with np.errstate(invalid="ignore", divide="ignore"):
        factor = ground / (airspeeds * cos_crab)
    return np.where(ok, omega * factor, omega)
