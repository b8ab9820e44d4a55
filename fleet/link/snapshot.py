"""The vehicles' states as one control tick reads them: `Telemetry`, numpy arrays over the
vehicles asked for, gathered from their fleet.link.state.VehicleState in one pass; and the
link state the recording logs (`link_frame`)."""

from __future__ import annotations

import functools
import struct
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fleet.link import geo
from fleet.link.state import VehicleState
from fleet.records import LinkFrame


@dataclass(frozen=True)
class Telemetry:
    """The latest state of a set of vehicles as arrays, for one control tick.

    Attributes:
        t: mission-clock time of the snapshot, seconds of vehicle time.
        ids: (N,) int system ids.
        positions: (N, 2) metres ENU.  altitudes: (N,) metres above home.
        headings: (N,) radians alpha.  speeds: (N,) m/s (airspeed, else ground speed).
        values: (N,) FIELD readings (NaN if none).  age: (N,) seconds of vehicle time since
            the position arrived.  alive: (N,) bool.  modes: (N,) int HEARTBEAT custom_mode
            (fleet.link.protocol.PlaneMode; -1 before the first heartbeat).
        velocities: (N, 2) m/s ENU over ground.  stamps: (N,) int64 tlog microseconds of the
            positions' arrival (VehicleState.stamp_position).
        heard: (N,) mission-clock seconds of the last packet of any kind (VehicleState.seen).
        silence: (N,) heard less the position's arrival, seconds (NaN before a position): how
            long the vehicle has been heard without a position.
        armed: (N,) bool.  landed: (N,) int MAV_LANDED_STATE (VehicleState.landed_state).
        status: (N,) int MAV_STATE of the last heartbeat (-1 before the first).
        walls: (N,) monotonic wall seconds the positions arrived (VehicleState.wall_position).
        read_at: (N,) mission-clock seconds the FIELD readings arrived (VehicleState.seen_field).
        reported: (N,) the positions' own times, the vehicle's clock (VehicleState.t_position).
        airspeeds: (N,) m/s, VFR_HUD's airspeed (NaN before one).  winds: (N, 2) m/s ENU, the
            autopilots' own wind estimates (WIND; NaN before one); wind_age: (N,) seconds since
            each arrived.
    """

    t: float
    ids: np.ndarray
    positions: np.ndarray
    altitudes: np.ndarray
    headings: np.ndarray
    speeds: np.ndarray
    values: np.ndarray
    age: np.ndarray
    alive: np.ndarray
    modes: np.ndarray
    velocities: np.ndarray | None = None
    stamps: np.ndarray | None = None
    heard: np.ndarray | None = None
    silence: np.ndarray | None = None
    armed: np.ndarray | None = None
    landed: np.ndarray | None = None
    status: np.ndarray | None = None
    walls: np.ndarray | None = None
    read_at: np.ndarray | None = None
    reported: np.ndarray | None = None
    airspeeds: np.ndarray | None = None
    winds: np.ndarray | None = None
    wind_age: np.ndarray | None = None


def speed_estimate(airspeed, groundspeed, v_east, v_north) -> np.ndarray:
    """Best airspeed estimate for turn planning, m/s, elementwise: VFR_HUD's airspeed, else its
    ground speed, else the ground speed of GLOBAL_POSITION_INT (v_east, v_north), else 0. NaN
    (not received yet) counts as missing."""
    ground = np.hypot(v_east, v_north)
    return np.where(airspeed > 0, airspeed,
                    np.where(groundspeed > 0, groundspeed, np.where(ground > 0, ground, 0.0)))


@functools.lru_cache(maxsize=64)
def _doubles(count: int) -> Callable[..., bytes]:
    """struct's packer of `count` float64s: it turns Python numbers into one buffer several
    times faster than numpy's conversion of a list (which checks every item's type first)."""
    return struct.Struct(f"{count}d").pack


def _table(rows: list, n: int, width: int) -> np.ndarray:
    """(n, width) float64 of the flat list `rows` (numbers, bools as 0/1)."""
    return np.frombuffer(_doubles(n * width)(*rows), dtype=float).reshape(n, width)


def best_speeds(states: list[VehicleState]) -> np.ndarray:
    """(N,) speed_estimate of each state, m/s."""
    rows: list = []
    add = rows.extend
    for s in states:
        add((s.airspeed, s.groundspeed, s.v_east, s.v_north))
    a = _table(rows, len(states), 4)
    return speed_estimate(a[:, 0], a[:, 1], a[:, 2], a[:, 3])


def telemetry(states: list[VehicleState], t: float) -> Telemetry:
    """Gather `states` into a `Telemetry` snapshot at mission time `t` (seconds)."""
    # This runs every control tick over every vehicle: one pass reads the attributes into one
    # flat list, struct converts it in one call, the rest is numpy over columns. The stamps go
    # through float64 exactly: tlog microseconds stay below 2**53 until the year 2255.
    rows: list = []
    add = rows.extend
    for s in states:
        add((s.sysid, s.east, s.north, s.altitude, s.yaw, s.airspeed, s.groundspeed, s.v_east,
             s.v_north, s.field_value, s.seen_position, s.alive, s.custom_mode, s.stamp_position,
             s.seen, s.armed, s.landed_state, s.system_status, s.wall_position, s.seen_field,
             s.t_position, s.wind_east, s.wind_north, s.seen_wind))
    (sysid, east, north, altitude, yaw, airspeed, groundspeed, v_east, v_north, value, seen_at,
     alive, mode, stamp, heard, armed, landed, status, wall, read_at, reported, wind_east,
     wind_north, seen_wind) = _table(rows, len(states), 24).T.copy()  # a row per column
    return Telemetry(
        t=t, ids=sysid.astype(int), positions=np.stack((east, north), axis=-1),
        altitudes=altitude, headings=geo.yaw_to_alpha(yaw),
        speeds=speed_estimate(airspeed, groundspeed, v_east, v_north), values=value,
        age=t - seen_at, alive=alive != 0, modes=mode.astype(int),
        velocities=np.stack((v_east, v_north), axis=-1), stamps=stamp.astype(np.int64),
        heard=heard, silence=heard - seen_at, armed=armed != 0, landed=landed.astype(int),
        status=status.astype(int), walls=wall, read_at=read_at, reported=reported,
        airspeeds=airspeed, winds=np.stack((wind_east, wind_north), axis=-1),
        wind_age=t - seen_wind)


def link_frame(states: list[VehicleState], t: float) -> LinkFrame:
    """Every vehicle's link state (alive, mode, armed) at mission time `t` (seconds), for the
    recording; the station and replay both log it."""
    return LinkFrame(
        t_vehicle=t,
        ids=np.array([s.sysid for s in states], dtype=int),
        alive=np.array([s.alive for s in states], dtype=bool),
        modes=tuple(s.mode for s in states),
        armed=np.array([s.armed for s in states], dtype=bool),
    )
