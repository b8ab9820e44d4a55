"""The control tick's record in the tlog (fleet.link.ticklog): a TUNNEL message pymavlink reads,
holding the tick's times and each network's vehicles."""

from __future__ import annotations

import numpy as np
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.link import ticklog
from fleet.link.tlog import TlogWriter


def test_a_record_round_trips_and_names_fleet_ids_of_its_network(tmp_path):
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    packet = ticklog.encode(mav, 12.25, 40.5, 0.98, np.array([251, 260, 504]), np.array([300]),
                            250, wind=(3.5, -2.25), wind_spread=0.5)
    with TlogWriter(tmp_path / "t.tlog") as tlog:
        tlog.write(packet, 1_700_000_000.25)
    conn = mavutil.mavlink_connection(str(tmp_path / "t.tlog"))
    msg = conn.recv_match()
    assert msg.get_type() == "TUNNEL" and msg.get_srcSystem() == 255
    assert msg.payload_type == ticklog.TICK_PAYLOAD > 32767  # a local experiment's type
    record = ticklog.decode(msg, 250)
    assert (record.t, record.now, record.rate) == (12.25, 40.5, 0.98)
    assert list(record.members) == [251, 260, 504] and list(record.back) == [300]
    assert list(record.wind) == [3.5, -2.25] and record.wind_spread == 0.5


def test_a_record_of_a_station_before_wind_reads_as_still_air():
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    packet = ticklog.encode(mav, 1.0, 2.0, 1.0, np.array([3]), np.array([], dtype=int), 0)
    msg = mavlink.MAVLink(None).parse_char(packet)
    msg.payload_length = ticklog.SIZE_CALM  # what the station wrote before the wind fields
    record = ticklog.decode(msg)
    assert list(record.members) == [3] and list(record.wind) == [0.0, 0.0]


def test_another_tunnel_payload_is_not_a_tick():
    msg = mavlink.MAVLink_tunnel_message(0, 0, 7, 3, [1, 2, 3] + [0] * 125)
    assert ticklog.decode(msg) is None
