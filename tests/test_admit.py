"""Who may join (fleet.link.admit) and what the roster does with the others: no I/O."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.link.admit import AdmitPolicy
from fleet.link.protocol import Roster
from fleet.mission.check import parse_mission as load_mission_text
from fleet.mission.layers import admit_policy
from fleet.records import EventKind

ARMED_GUIDED = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
                15)
UDPIN, OUT1, OUT2 = "udpin:0.0.0.0:14550", "udpout:127.0.0.1:14560", "udpout:127.0.0.1:14570"


def beat(roster, sysid, where=UDPIN, kind=mavlink.MAV_TYPE_FIXED_WING, t=1.0):
    return roster.heartbeat(t, sysid, 1, *ARMED_GUIDED, where, mavlink.MAV_STATE_ACTIVE, kind)


def test_only_the_named_aircraft_join_and_a_refused_one_is_named_once():
    roster = Roster(AdmitPolicy(frozenset({1, 2, 3})))
    assert beat(roster, 2)[0] is not None
    for _ in range(4):
        s, events = beat(roster, 42)
        assert s is None
        if _ == 0:
            [e] = events
            assert e.kind is EventKind.REFUSED and e.level == "error" and e.vehicle == 42
            assert e.text == (f"vehicle 42 on {UDPIN} refused (not named by the mission): its "
                              "packets are ignored")
        else:
            assert events == []
    assert 42 not in roster.states and roster.strays == {42: 4}


def test_an_endpoint_carries_as_many_aircraft_as_it_has_room_for():
    roster = Roster(AdmitPolicy(capacity={OUT1: 1, OUT2: 1}))
    assert beat(roster, 1, OUT1)[0] is not None
    assert beat(roster, 1, OUT1)[0] is not None  # the same one again
    s, [e] = beat(roster, 9, OUT1)
    assert s is None and f"{OUT1} carries 1 aircraft already" in e.text
    assert beat(roster, 9, OUT2)[0] is not None


def test_a_quadrotor_and_another_ground_station_are_refused_a_quadplane_is_not():
    roster = Roster()
    s, [e] = beat(roster, 7, kind=mavlink.MAV_TYPE_QUADROTOR)
    assert s is None and "a QUADROTOR, not a fixed-wing aircraft" in e.text
    assert beat(roster, 8, kind=mavlink.MAV_TYPE_VTOL_QUADROTOR)[0] is not None
    [e] = roster.not_vehicle(1.0, 254, mavlink.MAV_TYPE_GCS, UDPIN)
    assert e.text.startswith("system 254 on udpin:0.0.0.0:14550 refused (another ground station)")
    assert roster.not_vehicle(1.0, 8, mavlink.MAV_TYPE_ONBOARD_CONTROLLER, UDPIN) == []


def test_late_vehicles_join_only_if_the_mission_says_so():
    closed = AdmitPolicy(late=False, closed=True)
    assert "late" in closed.refusal(4, mavlink.MAV_TYPE_FIXED_WING, UDPIN, 0)
    assert AdmitPolicy(closed=True).refusal(4, mavlink.MAV_TYPE_FIXED_WING, UDPIN, 0) is None


FIELD = '[field]\nkind = "gaussian"\npeak = 1.0\ncentre = [0.0, 0.0]\nstd = 300.0\n'


def test_the_mission_builds_the_policy_its_vehicles_need():
    fake = load_mission_text(FIELD + '[swarm]\ncount = 4\n')
    policy = admit_policy(fake, [OUT1, OUT2])
    assert policy.sysids == {1, 2, 3, 4} and policy.capacity == {OUT1: 1, OUT2: 1}
    shared = load_mission_text(FIELD + f'[swarm]\ncount = 6\n[vehicles]\nkind = "endpoints"\n'
                               f'endpoints = ["{UDPIN}"]\nlate = false\n')
    policy = admit_policy(shared, [UDPIN])
    assert policy.sysids == frozenset() and policy.capacity == {UDPIN: 6} and not policy.late
    named = load_mission_text(FIELD + f'[vehicles]\nkind = "endpoints"\nendpoints = ["{UDPIN}"]\n'
                              'sysids = [11, 12, 13, 14]\n')
    assert admit_policy(named, [UDPIN]).sysids == {11, 12, 13, 14}
