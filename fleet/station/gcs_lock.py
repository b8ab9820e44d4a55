"""Locking an aircraft to this station (`[link] enforce_gcs`), whatever ArduPilot calls it.

ArduPilot carries out packets only from its own system id and the GCS's once "GCS sysid
enforcement" is on (GCS_MAVLINK::accept_packet). The parameters have moved between versions:
the GCS's system id is SYSID_MYGCS up to 4.6 and MAV_GCS_SYSID from 4.7; the enforcement is a
parameter of its own, SYSID_ENFORCE = 1, in older firmware and bit 0 (GCS_SYSID_ENFORCE) of
MAV_OPTIONS in newer. Admission reads all four names (PARAM_REQUEST_READ: a firmware without one
does not answer) and `plan` picks the two sets that lock the aircraft from what it answered,
keeping MAV_OPTIONS's other bits.
"""

from __future__ import annotations

GCS_ID_PARAMS = ("SYSID_MYGCS", "MAV_GCS_SYSID")
ENFORCE_PARAM, OPTIONS_PARAM = "SYSID_ENFORCE", "MAV_OPTIONS"
OPTION_GCS_SYSID_ENFORCE = 1  # bit 0 of MAV_OPTIONS
NAMES = (*GCS_ID_PARAMS, ENFORCE_PARAM, OPTIONS_PARAM)

Setting = tuple[str, float, int]  # (parameter, value, MAV_PARAM_TYPE)


def plan(found: dict[str, tuple[float, int]], gcs_sysid: int) -> tuple[Setting, Setting] | str:
    """The two parameter sets, in order, that lock an aircraft to system `gcs_sysid`, from the
    parameters it answered (name -> (value, MAV_PARAM_TYPE)); or why it cannot be locked."""
    gcs = next((name for name in GCS_ID_PARAMS if name in found), None)
    if gcs is None:
        return f"it has neither {' nor '.join(GCS_ID_PARAMS)}"
    first = (gcs, float(gcs_sysid), found[gcs][1])
    if ENFORCE_PARAM in found:
        return first, (ENFORCE_PARAM, 1.0, found[ENFORCE_PARAM][1])
    if OPTIONS_PARAM in found:
        value, kind = found[OPTIONS_PARAM]
        return first, (OPTIONS_PARAM, float(int(value) | OPTION_GCS_SYSID_ENFORCE), kind)
    return f"it has neither {ENFORCE_PARAM} nor {OPTIONS_PARAM}"
