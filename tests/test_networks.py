"""Several MAVLink networks on one link: two fake swarms, both with a system id 7, are two
aircraft with two fleet ids (fleet.link.network), over real UDP."""

from __future__ import annotations

from collections import Counter

import pytest
from fakes_util import fakes
from pymavlink import mavutil

from fleet.link import network
from fleet.link.actions import Action
from fleet.link.link import Link
from fleet.link.protocol import PlaneMode
from fleet.link.tlog import TlogWriter

# Live: real processes or sockets on 127.0.0.1, on their clocks (run one at a time).
pytestmark = pytest.mark.e2e

HOME = (-35.363261, 149.165230)  # the fakes' default home (SITL CMAC)
OFFSET = 250


def spin(link, vehicle_seconds, until=lambda: False):
    end = link.clock.now() + vehicle_seconds
    while link.clock.now() < end and not until():
        link.poll(0.05)


def endpoints(base: int, n: int) -> list[str]:
    return [f"udpout:127.0.0.1:{base + 10 * i}" for i in range(n)]


def test_split_makes_networks_of_at_most_250_with_contiguous_fleet_ids():
    assert network.split(1000) == [(0, 250), (250, 250), (500, 250), (750, 250)]
    assert network.split(7) == [(0, 7)]
    assert network.split(251) == [(0, 250), (250, 1)]
    assert network.Network("net2", 250, ()).fleet_id(7) == 257


def test_two_networks_with_the_same_system_ids_are_two_swarms(tmp_path):
    with fakes(vehicles=7, speedup=5.0) as (_, base_a), \
         fakes(vehicles=7, speedup=5.0) as (_, base_b):
        specs = endpoints(base_a, 7) + endpoints(base_b, 7)
        offsets = [0] * 7 + [OFFSET] * 7
        logs = {0: TlogWriter(tmp_path / "net1.tlog"), OFFSET: TlogWriter(tmp_path / "net2.tlog")}
        with Link(specs, origin=HOME, id_offsets=offsets, tlogs=logs) as link:
            ids = link.wait_for_vehicles(14, timeout=10.0)
            assert ids == [*range(1, 8), *range(OFFSET + 1, OFFSET + 8)]
            # Each fleet id is pinned to its own network's endpoint.
            assert link.route(7).endpoint.spec == specs[6]
            assert link.route(OFFSET + 7).endpoint.spec == specs[13]
            # A command to fleet id 257 reaches system 7 of the second network only.
            Action(link).set_mode(OFFSET + 7, PlaneMode.CIRCLE)
            spin(link, 2.0, lambda: link.states[OFFSET + 7].custom_mode == PlaneMode.CIRCLE)
            assert link.states[OFFSET + 7].custom_mode == PlaneMode.CIRCLE
            assert link.states[7].custom_mode != PlaneMode.CIRCLE
            assert link.traffic.up[7] > 0 and link.traffic.up[OFFSET + 7] > 0
            assert link.traffic.down[OFFSET + 7] > link.traffic.down[7]  # the command
        for w in logs.values():
            w.close()
    # One tlog per network, each MAVLink of its own network alone (system ids 1..7 and 255),
    # readable by pymavlink as MAVProxy writes them.
    for name in ("net1", "net2"):
        conn = mavutil.mavlink_connection(str(tmp_path / f"{name}.tlog"))
        sources, modes = Counter(), []
        while (msg := conn.recv_match()) is not None:
            sources[msg.get_srcSystem()] += 1
            if msg.get_type() == "COMMAND_LONG":
                modes.append((msg.target_system, msg.param2))
        assert set(sources) == {*range(1, 8), 255}, (name, sources)
        # The mode command went out on the second network, to its system id 7.
        expected = [(7, float(PlaneMode.CIRCLE))] if name == "net2" else []
        assert modes == expected, (name, modes)


@pytest.mark.parametrize("offset", [0, OFFSET])
def test_the_pack_of_a_command_names_the_system_id_on_its_network(offset):
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    class Ep:
        id_offset = offset
        packer = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)

    msg = mavlink.MAVLink_command_long_message(offset + 7, 1, 176, 0, 1, 15, 0, 0, 0, 0, 0)
    data = network.pack(msg, Ep())
    decoded = mavlink.MAVLink(None).decode(bytearray(data))
    assert decoded.target_system == 7
    assert msg.target_system == offset + 7  # the caller's message keeps its fleet id


def test_a_packet_claiming_a_system_id_past_its_network_is_dropped_as_a_stray():
    """A network of three (fleet ids 251..253) heard on one udpin port: a sender claiming
    system id 5 there would be fleet id 255, another network's aircraft; it is not believed."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from fakes.ports import free_base_port

    port = free_base_port(1)
    with Link([f"udpin:127.0.0.1:{port}"], origin=HOME, id_offsets=[OFFSET],
              sysid_limits=[3]) as link:
        senders = {s: mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=s,
                                                 source_component=1) for s in (2, 5)}
        end = link.clock.now() + 2.0
        while link.clock.now() < end:
            for conn in senders.values():
                conn.mav.heartbeat_send(mavlink.MAV_TYPE_FIXED_WING,
                                        mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0)
            link.poll(0.05)
        assert sorted(link.states) == [OFFSET + 2]
        assert link.roster.strays.get(OFFSET + 5, 0) > 0
