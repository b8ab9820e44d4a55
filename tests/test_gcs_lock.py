"""Locking an aircraft to the station ([link] enforce_gcs) with whichever GCS parameters its
ArduPilot generation has: the plan (pure) and the fakes' two generations."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from fakes import params as P
from fleet.station.gcs_lock import plan

INT8, INT16 = M.MAV_PARAM_TYPE_INT8, M.MAV_PARAM_TYPE_INT16


def test_older_firmware_is_locked_with_sysid_mygcs_then_sysid_enforce():
    found = {"SYSID_MYGCS": (255.0, INT16), "SYSID_ENFORCE": (0.0, INT8)}
    assert plan(found, 255) == (("SYSID_MYGCS", 255.0, INT16), ("SYSID_ENFORCE", 1.0, INT8))


def test_newer_firmware_gets_bit_0_of_mav_options_and_keeps_its_other_bits():
    found = {"MAV_GCS_SYSID": (1.0, INT16), "MAV_OPTIONS": (6.0, INT16)}
    assert plan(found, 255) == (("MAV_GCS_SYSID", 255.0, INT16), ("MAV_OPTIONS", 7.0, INT16))
    # a generation between them: SYSID_MYGCS with MAV_OPTIONS
    found = {"SYSID_MYGCS": (255.0, INT16), "MAV_OPTIONS": (0.0, INT16)}
    assert plan(found, 255)[1] == ("MAV_OPTIONS", 1.0, INT16)


@pytest.mark.parametrize("found, says", [
    ({}, "neither SYSID_MYGCS nor MAV_GCS_SYSID"),
    ({"MAV_OPTIONS": (0.0, INT16)}, "neither SYSID_MYGCS nor MAV_GCS_SYSID"),
    ({"SYSID_MYGCS": (255.0, INT16)}, "neither SYSID_ENFORCE nor MAV_OPTIONS"),
])
def test_an_aircraft_without_the_parameters_cannot_be_locked_and_says_why(found, says):
    assert says in plan(found, 255)


@pytest.mark.parametrize("generation, gcs, switch", [("4.5", "SYSID_MYGCS", "SYSID_ENFORCE"),
                                                     ("4.7", "MAV_GCS_SYSID", "MAV_OPTIONS")])
def test_each_fake_generation_has_its_own_pair_and_obeys_it(generation, gcs, switch):
    names = {P.NAMES[k] for k in P.visible(generation)}
    other = {n for pair in P.GENERATIONS.values() for n in pair} - {gcs, switch}
    assert {gcs, switch} <= names and not other & names
    row = P.default_array(1)[0]
    assert P.gcs_lock(row, generation) == (255, False)
    row[P.INDEX[gcs]], row[P.INDEX[switch]] = 42, 3 if switch == "MAV_OPTIONS" else 1
    assert P.gcs_lock(row, generation) == (42, True)
    row[P.INDEX[switch]] = 2 if switch == "MAV_OPTIONS" else 0  # another option bit only
    assert P.gcs_lock(np.asarray(row), generation) == (42, False)
