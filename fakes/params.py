"""The ArduPlane parameters the fake exposes, as one (N, K) array for the whole fleet.

Every vehicle has its own copy; the physics reads columns of the array, so a PARAM_SET of
ROLL_LIMIT_DEG on one vehicle changes that vehicle's bank limit at the next physics step.
"""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

INT8 = mavlink.MAV_PARAM_TYPE_INT8
INT16 = mavlink.MAV_PARAM_TYPE_INT16
INT32 = mavlink.MAV_PARAM_TYPE_INT32
REAL32 = mavlink.MAV_PARAM_TYPE_REAL32

# (name, ArduPlane default, MAVLink type). Names and units as ArduPlane 4.5 has them.
TABLE: tuple[tuple[str, float, int], ...] = (
    ("SYSID_THISMAV", 1, INT16),
    ("SYSID_MYGCS", 255, INT16),
    ("SYSID_ENFORCE", 0, INT8),
    ("MAV_GCS_SYSID", 255, INT16),
    ("MAV_OPTIONS", 0, INT16),
    ("ROLL_LIMIT_DEG", 45.0, REAL32),
    ("PTCH_LIM_MAX_DEG", 20.0, REAL32),
    ("PTCH_LIM_MIN_DEG", -25.0, REAL32),
    ("AIRSPEED_CRUISE", 15.0, REAL32),
    ("AIRSPEED_MIN", 9.0, INT16),
    ("AIRSPEED_MAX", 30.0, INT16),
    ("TKOFF_ALT", 50.0, REAL32),
    ("WP_LOITER_RAD", 60, INT16),
    ("RTL_RADIUS", 0, INT16),
    ("RTL_ALTITUDE", 100.0, REAL32),
    ("TECS_CLMB_MAX", 5.0, REAL32),
    ("TECS_SINK_MAX", 5.0, REAL32),
    ("FS_GCS_ENABL", 0, INT8),
    ("SIM_SPEEDUP", 1.0, REAL32),
    ("SIM_WIND_SPD", 0.0, REAL32),
    ("SIM_WIND_DIR", 180.0, REAL32),
    ("SIM_WIND_TURB", 0.0, REAL32),
)

NAMES: tuple[str, ...] = tuple(row[0] for row in TABLE)
TYPES: tuple[int, ...] = tuple(row[2] for row in TABLE)
INDEX: dict[str, int] = {name: k for k, name in enumerate(NAMES)}
COUNT = len(TABLE)

# The GCS's system id and its enforcement, as each ArduPilot generation names them: up to 4.6
# SYSID_MYGCS and a parameter SYSID_ENFORCE; from 4.7 MAV_GCS_SYSID and bit 0 of MAV_OPTIONS.
# A fake has one generation's pair; the other pair is not there (no PARAM_VALUE for it).
GENERATIONS = {"4.5": ("SYSID_MYGCS", "SYSID_ENFORCE"), "4.7": ("MAV_GCS_SYSID", "MAV_OPTIONS")}


def visible(generation: str) -> tuple[int, ...]:
    """Indices of the parameters a fake of ArduPilot `generation` has, in table order."""
    hidden = {name for g, pair in GENERATIONS.items() if g != generation for name in pair}
    return tuple(k for k, name in enumerate(NAMES) if name not in hidden)


def gcs_lock(values, generation: str) -> tuple[int, bool]:
    """(the GCS system id, whether only it is obeyed) from one vehicle's parameter row."""
    gcs, enforce = GENERATIONS[generation]
    flag = int(values[INDEX[enforce]])
    return int(values[INDEX[gcs]]), bool(flag & 1 if enforce == "MAV_OPTIONS" else flag)


def default_array(n: int) -> np.ndarray:
    """(n, COUNT) float64 array of defaults, one row per vehicle; SYSID_THISMAV = 1..n."""
    values = np.tile(np.array([row[1] for row in TABLE], dtype=float), (n, 1))
    values[:, INDEX["SYSID_THISMAV"]] = np.arange(1, n + 1)
    return values


def coerce(index: int, value: float) -> float:
    """The value a parameter of its type really stores (integers truncate as AP_Param does)."""
    if TYPES[index] != REAL32:
        return float(int(value))
    return float(np.float32(value))
