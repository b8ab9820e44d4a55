"""The fakes look like ArduPlane SITL on the wire: ports, heartbeats, streams, commands."""

from __future__ import annotations

import os
import random
import socket
import time

import pytest
from fakes_util import Client, fakes, free_base_port
from pymavlink import mavutil

# Live: real processes or sockets on 127.0.0.1, on their clocks (run one at a time).
pytestmark = pytest.mark.e2e

M = mavutil.mavlink


def test_each_vehicle_heartbeats_as_an_armed_arduplane_on_its_own_port():
    with fakes(vehicles=3, speedup=5) as (_, base):
        for i in range(3):
            c = Client(base + 10 * i)
            hb = c.recv("HEARTBEAT")
            assert hb is not None
            assert hb.get_srcSystem() == i + 1 and hb.get_srcComponent() == 1
            assert hb.type == M.MAV_TYPE_FIXED_WING
            assert hb.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA
            assert hb.custom_mode == 12  # LOITER
            assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
            assert hb.get_header().mlen is not None and c.conn.WIRE_PROTOCOL_VERSION == "2.0"
            c.close()


def test_requested_message_intervals_are_met_within_20_percent():
    with fakes(vehicles=1, speedup=5) as (_, base):
        c = Client(base)
        c.interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 20)
        c.interval(M.MAVLINK_MSG_ID_ATTITUDE, 10)
        c.interval(M.MAVLINK_MSG_ID_VFR_HUD, -1)
        c.recv("ATTITUDE")
        got = c.collect(["GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "SYSTEM_TIME"], 4.0)
        count = {k: sum(m.get_type() == k for m in got) for k in
                 ("GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "SYSTEM_TIME")}
        assert abs(count["GLOBAL_POSITION_INT"] / 4.0 - 20) <= 0.2 * 20
        assert abs(count["ATTITUDE"] / 4.0 - 10) <= 0.2 * 10
        assert count["VFR_HUD"] == 0
        assert 3 <= count["SYSTEM_TIME"] <= 5  # the 1 Hz default before any request
        c.mav.command_long_send(1, 1, M.MAV_CMD_GET_MESSAGE_INTERVAL, 0,
                                M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 0, 0, 0, 0, 0, 0)
        assert c.recv("MESSAGE_INTERVAL").interval_us == 50000


def test_unknown_command_is_unsupported_and_bad_parameters_denied():
    with fakes(vehicles=1, speedup=2) as (_, base):
        c = Client(base)
        assert c.command(31999).result == M.MAV_RESULT_UNSUPPORTED
        assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000).result == M.MAV_RESULT_DENIED
        # GUIDED-only commands fail in LOITER, as ArduPlane's do.
        ack = c.command(M.MAV_CMD_GUIDED_CHANGE_ALTITUDE, 0, 0, 0, 0, 0, 0, 150)
        assert ack.result == M.MAV_RESULT_FAILED


def test_requested_messages_mission_and_timesync_answered():
    with fakes(vehicles=1, speedup=2) as (_, base):
        c = Client(base)
        ack = c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        version = c.recv("AUTOPILOT_VERSION")
        assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION)
        home = c.recv("HOME_POSITION")
        assert (home.latitude, home.longitude, home.altitude) == (-353632610, 1491652300, 584000)
        c.mav.mission_request_list_send(1, 1, M.MAV_MISSION_TYPE_MISSION)
        assert c.recv("MISSION_COUNT").count == 1  # ArduPilot's home is item 0
        c.mav.timesync_send(0, 123456789)
        sync = c.recv("TIMESYNC")
        assert sync.get_srcSystem() == 1 and sync.ts1 == 123456789 and sync.tc1 > 0


def test_speedup_10_with_five_aircraft_runs_sim_time_ten_times_wall():
    with fakes(vehicles=5, speedup=10) as (_, base):
        c = Client(base + 40, target=5)
        c.interval(M.MAVLINK_MSG_ID_SYSTEM_TIME, 10)
        first = c.recv("SYSTEM_TIME")
        wall0, sim0 = time.monotonic(), first.time_boot_ms
        time.sleep(4.0)
        # The freshest sample: drain what queued, then take the next.
        while c.conn.recv_match(type="SYSTEM_TIME", blocking=False) is not None:
            pass
        last = c.recv("SYSTEM_TIME")
        wall = time.monotonic() - wall0
        ratio = (last.time_boot_ms - sim0) / 1000.0 / wall
        print(f"speed-up measured {ratio:.2f} (asked 10)")
        assert 9.0 <= ratio <= 11.0


def test_garbage_datagrams_are_dropped_and_the_vehicle_keeps_serving():
    with fakes(vehicles=1, speedup=2) as (_, base):
        c = Client(base)
        assert c.recv("HEARTBEAT") is not None
        rng = random.Random(3)
        good = c.mav.command_long_encode(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                         M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
        frame = bytearray(good.pack(c.mav))
        bad_crc = bytearray(frame)
        bad_crc[-1] ^= 0xFF
        junk = [os.urandom(rng.randrange(1, 300)) for _ in range(50)]
        junk += [bytes(frame[:k]) for k in range(1, len(frame))]
        junk += [bytes(bad_crc), b"\xfd" * 280, b"\xfe\xff" + bytes(300), b""]
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for data in junk:
            sock.sendto(data, ("127.0.0.1", base))
        sock.close()
        nan = float("nan")
        assert c.command(M.MAV_CMD_DO_SET_MODE, nan, nan).result == M.MAV_RESULT_DENIED
        assert c.command(31999).result == M.MAV_RESULT_UNSUPPORTED
        ack = c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert ack.result == M.MAV_RESULT_ACCEPTED


def test_gcs_mode_sends_every_vehicle_to_one_address_demuxed_by_sysid():
    gcs_port = free_base_port(1)
    with fakes("--gcs", f"127.0.0.1:{gcs_port}", vehicles=3, speedup=5) as (_, base):
        conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255,
                                          source_component=190)
        seen = set()
        deadline = time.monotonic() + 15
        while len(seen) < 3 and time.monotonic() < deadline:
            hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if hb is not None:
                seen.add(hb.get_srcSystem())
        assert seen == {1, 2, 3}
        # Sent to vehicle 1's port but addressed to system 3: vehicle 3 answers.
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", 0))
        msg = conn.mav.command_long_encode(3, 1, 31999, 0, 0, 0, 0, 0, 0, 0, 0)
        conn.close()
        conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255)
        sock.sendto(msg.pack(conn.mav), ("127.0.0.1", base))
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=10)
        assert ack is not None and ack.get_srcSystem() == 3 and ack.command == 31999
        sock.close()
        conn.close()


def test_injected_rejections_fail_the_first_commands_then_accept():
    with fakes("--reject", "1:DO_SET_MODE:2", vehicles=1, speedup=2) as (_, base):
        c = Client(base)
        guided = (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 15)
        assert c.command(M.MAV_CMD_DO_SET_MODE, *guided).result == M.MAV_RESULT_FAILED
        assert c.command(M.MAV_CMD_DO_SET_MODE, *guided).result == M.MAV_RESULT_FAILED
        assert c.command(M.MAV_CMD_DO_SET_MODE, *guided).result == M.MAV_RESULT_ACCEPTED
        assert c.recv("HEARTBEAT", cond=lambda m: m.custom_mode == 15) is not None
