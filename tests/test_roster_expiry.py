"""The roster's losses: a vehicle not heard for LOST_AFTER s of mission time is lost, at the
first housekeeping past it, however the scans are spared in between (pure: no I/O)."""

from __future__ import annotations

import numpy as np
import pytest

from fleet.link.protocol import LOST_AFTER, Roster

ARMED = 128  # MAV_MODE_FLAG_SAFETY_ARMED
GUIDED = 15


def beat(roster: Roster, t: float, *sysids: int) -> None:
    for sysid in sysids:
        s, _ = roster.heartbeat(t, sysid, 1, ARMED, GUIDED)
        assert s is not None


def lost_at(roster: Roster, start: float, until: float, step: float = 0.02
            ) -> dict[int, float]:
    """The mission time each vehicle was lost at, housekeeping every `step` s from `start`
    up to `until`."""
    out: dict[int, float] = {}
    for t in np.arange(start, until, step):
        for e in roster.expire(float(t)):
            out[e.vehicle] = float(t)
    return out


def test_each_vehicle_is_lost_within_a_housekeeping_of_its_silence_however_heard():
    r = Roster()
    beat(r, 0.0, 1, 2)
    assert lost_at(r, 0.0, 2.0) == {}
    beat(r, 2.0, 1)  # vehicle 1 heard again; 2 silent since 0
    lost = lost_at(r, 2.0, 3.2)
    assert lost.keys() == {2} and lost[2] == pytest.approx(LOST_AFTER, abs=0.03)
    beat(r, 3.2, 3)  # joins after the scan that found the oldest
    lost = lost_at(r, 3.2, 7.0)
    assert lost[1] == pytest.approx(2.0 + LOST_AFTER, abs=0.03)
    assert lost[3] == pytest.approx(3.2 + LOST_AFTER, abs=0.03)


def test_a_vehicle_joining_or_back_after_all_were_lost_is_lost_again_in_time():
    r = Roster()
    beat(r, 0.0, 1)
    assert lost_at(r, 0.0, 5.0).keys() == {1}
    beat(r, 5.0, 2)  # nobody alive at the last scans: a newcomer
    beat(r, 5.5, 1)  # back
    lost = lost_at(r, 5.0, 10.0)
    assert lost == pytest.approx({2: 5.0 + LOST_AFTER, 1: 5.5 + LOST_AFTER}, abs=0.03)
    assert all(not s.alive for s in r.states.values())
