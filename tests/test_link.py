"""fleet.link against minimal pymavlink peers on real UDP sockets (threads of the test).

The peers act like ArduPlane at a speed-up: heartbeat at 1 Hz and GLOBAL_POSITION_INT at 10 Hz
of their simulated time, COMMAND_ACK for the commands they know, UNSUPPORTED for the rest.
"""

import math
import socket
import threading
import time

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet import angles
from fleet.errors import CommandRejected, LinkError
from fleet.link import geo
from fleet.link.actions import Action
from fleet.link.link import Link
from fleet.link.tlog import TlogWriter
from fleet.link.turns import TurnConfig, Turns

# Live: real processes or sockets on 127.0.0.1, on their clocks (run one at a time).
pytestmark = pytest.mark.e2e

ORIGIN = (47.397742, 8.545594)
SPEEDUP = 5.0
FRAME = geo.LocalFrame(*ORIGIN)


def free_port(kind=socket.SOCK_DGRAM):
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Peer(threading.Thread):
    """A fake aircraft on a UDP socket: listens on `port`, or sends to `gcs` (udpin tests)."""

    def __init__(self, sysid, port=None, gcs=None, east=0.0, north=0.0, answer=True):
        super().__init__(daemon=True)
        self.sysid, self.east, self.north, self.answer = sysid, east, north, answer
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.parser = mavlink.MAVLink(None)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port or 0))
        self.sock.settimeout(0.005)
        self.gcs = gcs
        self.mode = 5
        self.silent = False
        self.garbage = False
        self.received = []
        self.t0 = time.monotonic()
        self.stop_flag = threading.Event()

    def sim_time(self):
        return (time.monotonic() - self.t0) * SPEEDUP

    def send(self, msg):
        if self.gcs is not None and not self.silent:
            self.sock.sendto(msg.pack(self.mav), self.gcs)

    def run(self):
        next_hb = next_pos = 0.0
        while not self.stop_flag.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
                self.gcs = self.gcs or addr
                for m in self.parser.parse_buffer(data) or ():
                    self.received.append(m)
                    if m.get_type() == "COMMAND_LONG" and self.answer:
                        self.on_command(m)
            except TimeoutError:
                pass
            t = self.sim_time()
            if t >= next_hb:
                next_hb = t + 1.0
                base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                self.send(mavlink.MAVLink_heartbeat_message(1, 3, base, self.mode, 4, 3))
            if t >= next_pos:
                next_pos = t + 0.1
                lat, lon = FRAME.to_geodetic(self.east, self.north)
                self.send(mavlink.MAVLink_global_position_int_message(
                    int(t * 1000), round(lat * 1e7), round(lon * 1e7), 0, 50_000, 0, 0, 0, 9000))
                if self.garbage and self.gcs is not None:
                    bad_crc = bytearray(mavlink.MAVLink_heartbeat_message(
                        1, 3, 0, 99, 4, 3).pack(self.mav))
                    bad_crc[-1] ^= 0xFF
                    self.sock.sendto(bytes(bad_crc), self.gcs)
                    self.sock.sendto(b"\xfd\x09\x00\x00 junk, not a packet", self.gcs)
        self.sock.close()

    def on_command(self, m):
        result = mavlink.MAV_RESULT_UNSUPPORTED
        if m.command == mavlink.MAV_CMD_DO_SET_MODE:
            self.mode, result = int(m.param2), mavlink.MAV_RESULT_ACCEPTED
        elif m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = mavlink.MAV_RESULT_ACCEPTED
        self.send(mavlink.MAVLink_command_ack_message(m.command, result, 0, 0, 255, 190))

    def commands(self, command):
        return [m for m in self.received
                if m.get_type() == "COMMAND_LONG" and m.command == command]

    def stop(self):
        self.stop_flag.set()
        self.join()


def spin(link, seconds):
    """Poll for `seconds` of wall time; return every event."""
    events, deadline = [], time.monotonic() + seconds
    while (left := deadline - time.monotonic()) > 0:
        events += link.poll(min(left, 0.05))
    return events


@pytest.fixture
def peers(request):
    started = []

    def start(*args, **kwargs):
        p = Peer(*args, **kwargs)
        p.start()
        started.append(p)
        return p

    yield start
    for p in started:
        p.stop()


def test_vehicles_are_found_by_system_id_at_their_enu_positions(peers):
    a = peers(1, free_port(), east=120.0, north=-40.0)
    b = peers(2, free_port(), east=-300.0, north=250.0)
    with Link([f"udpout:127.0.0.1:{a.sock.getsockname()[1]}",
               f"udpout:127.0.0.1:{b.sock.getsockname()[1]}"], ORIGIN) as link:
        assert link.wait_for_vehicles(2, timeout=5.0) == [1, 2]
        spin(link, 0.2)
        snap = link.telemetry()
        np.testing.assert_allclose(snap.positions, [[120.0, -40.0], [-300.0, 250.0]], atol=0.02)
        np.testing.assert_allclose(snap.altitudes, [50.0, 50.0])
        np.testing.assert_allclose(snap.headings, [0.0, 0.0], atol=1e-9)  # hdg 90 deg = East
        assert link.states[1].mode == "FBWA"
        assert link.clock.rate > 0


def test_one_shared_udpin_port_demultiplexes_vehicles_by_system_id(peers):
    port = free_port()
    with Link([f"udpin:127.0.0.1:{port}"], ORIGIN) as link:
        for sysid in (3, 4, 5):
            peers(sysid, gcs=("127.0.0.1", port), east=10.0 * sysid)
        assert link.wait_for_vehicles(3, timeout=5.0) == [3, 4, 5]
        spin(link, 0.2)
        np.testing.assert_allclose(link.telemetry().positions[:, 0], [30.0, 40.0, 50.0],
                                   atol=0.02)
        Action(link).set_mode(4, "GUIDED")
        spin(link, 1.0 / SPEEDUP + 0.1)
        assert link.states[4].mode == "GUIDED"


def test_gcs_heartbeat_is_system_255_component_190_at_1_hz_of_vehicle_time(peers):
    p = peers(1, free_port())
    with Link([f"udpout:127.0.0.1:{p.sock.getsockname()[1]}"], ORIGIN) as link:
        link.wait_for_vehicles(1, timeout=5.0)
        spin(link, 0.6)  # the clock learns the peer's speed-up
        before = len([m for m in p.received if m.get_type() == "HEARTBEAT"])
        spin(link, 1.2)  # 6 s of the peer's time
        hbs = [m for m in p.received if m.get_type() == "HEARTBEAT"]
    assert 5 <= len(hbs) - before <= 7, "heartbeats must follow vehicle time (1 Hz)"
    assert (hbs[0].get_srcSystem(), hbs[0].get_srcComponent()) == (255, 190)
    assert hbs[0].type == mavlink.MAV_TYPE_GCS


def test_accepted_command_resolves_and_unsupported_raises_naming_the_result(peers):
    p = peers(1, free_port())
    with Link([f"udpout:127.0.0.1:{p.sock.getsockname()[1]}"], ORIGIN) as link:
        link.wait_for_vehicles(1, timeout=5.0)
        handle = Action(link).set_mode(1, "GUIDED")
        assert handle.ok and handle.result == mavlink.MAV_RESULT_ACCEPTED
        assert handle.attempts == 1
        with pytest.raises(CommandRejected, match=r"vehicle 1: .*ARM_DISARM.*UNSUPPORTED"):
            Action(link).arm(1)
        events = link.poll(0.0)
    assert any("UNSUPPORTED" in e.text and e.level == "error" for e in events)


def test_stream_requests_to_one_vehicle_queue_one_at_a_time_and_all_get_acked(peers):
    p = peers(1, free_port())
    with Link([f"udpout:127.0.0.1:{p.sock.getsockname()[1]}"], ORIGIN) as link:
        link.wait_for_vehicles(1, timeout=5.0)
        rates = {"GLOBAL_POSITION_INT": 20, "ATTITUDE": 10}
        handles = link.wait(Action(link).request_streams(rates))
    assert all(h.ok and h.attempts == 1 for h in handles)
    sent = p.commands(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)
    assert [(m.param1, m.param2) for m in sent] == [
        (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 50_000.0),
        (mavlink.MAVLINK_MSG_ID_ATTITUDE, 100_000.0)]


def test_commands_to_one_vehicle_are_paced_by_the_spacing_and_vehicles_side_by_side(peers):
    """A link budget's share for commands (command_spacing, s of vehicle time): four stream
    requests to each of two vehicles take three spacings, not one burst, and not six."""
    a, b = peers(1, free_port()), peers(2, free_port())
    spacing = 0.5  # s of vehicle time
    with Link([f"udpout:127.0.0.1:{a.sock.getsockname()[1]}",
               f"udpout:127.0.0.1:{b.sock.getsockname()[1]}"], ORIGIN,
              command_spacing=spacing) as link:
        link.wait_for_vehicles(2, timeout=5.0)
        spin(link, 1.0)  # let the clock fit the speed-up
        rates = {"GLOBAL_POSITION_INT": 20, "ATTITUDE": 10, "VFR_HUD": 2, "SYS_STATUS": 1}
        start = link.clock.now()
        handles = link.wait(Action(link).request_streams(rates))
        took = link.clock.now() - start
    assert all(h.ok and h.attempts == 1 for h in handles)
    assert 3 * spacing - 0.1 <= took < 5 * spacing, took
    for peer in (a, b):
        assert len(peer.commands(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)) == 4


def test_unanswered_command_is_retried_with_confirmation_then_fails_clearly(peers):
    p = peers(1, free_port(), answer=False)
    with Link([f"udpout:127.0.0.1:{p.sock.getsockname()[1]}"], ORIGIN,
              command_timeout=0.2 * SPEEDUP) as link:
        link.wait_for_vehicles(1, timeout=5.0)
        with pytest.raises(CommandRejected, match="no COMMAND_ACK after 3 tries"):
            Action(link).set_mode(1, "GUIDED")
    time.sleep(0.05)
    confirmations = [m.confirmation for m in p.commands(mavlink.MAV_CMD_DO_SET_MODE)]
    assert confirmations == [0, 1, 2]


def test_silenced_vehicle_is_lost_within_3_s_of_vehicle_time_and_back_later(peers):
    a, b = peers(1, free_port()), peers(2, free_port())
    with Link([f"udpout:127.0.0.1:{a.sock.getsockname()[1]}",
               f"udpout:127.0.0.1:{b.sock.getsockname()[1]}"], ORIGIN) as link:
        link.wait_for_vehicles(2, timeout=5.0)
        spin(link, 1.0)  # let the clock fit the speed-up
        assert link.clock.rate == pytest.approx(SPEEDUP, rel=0.1)
        a.silent = True
        silenced = link.clock.now()
        lost = None
        b_before = link.states[2].t_position
        while lost is None and link.clock.now() - silenced < 6.0:
            lost = next((e for e in link.poll(0.05) if "lost" in e.text), None)
        assert lost is not None and lost.vehicle == 1
        assert lost.t_vehicle - silenced <= 3.0 + 1.0 + 0.3  # last heartbeat up to 1 s before
        assert link.ids() == [2]
        assert link.states[2].t_position > b_before
        a.silent = False
        back = None
        while back is None and link.clock.now() - silenced < 12.0:
            back = next((e for e in link.poll(0.05) if "back" in e.text), None)
        assert back is not None and back.vehicle == 1
        assert link.ids() == [1, 2]


def test_bad_packets_are_counted_and_dropped_on_one_link_while_the_other_works(peers):
    a, b = peers(1, free_port()), peers(2, free_port())
    with Link([f"udpout:127.0.0.1:{a.sock.getsockname()[1]}",
               f"udpout:127.0.0.1:{b.sock.getsockname()[1]}"], ORIGIN) as link:
        link.wait_for_vehicles(2, timeout=5.0)
        deadline = time.monotonic() + 5.0
        while not all(np.isfinite(link.states[i].t_position) for i in (1, 2)):
            assert time.monotonic() < deadline, "no positions from the peers"
            link.poll(0.05)  # a heartbeat can come before the first position
        a.garbage = True
        t_a, t_b = link.states[1].t_position, link.states[2].t_position
        spin(link, 0.6)
        ep, addr = link.route(1)
        assert ep.bad_by_source.get(addr, 0) >= 6
        assert link.states[1].mode == "FBWA"  # the corrupt heartbeat said mode 99
        ep, addr = link.route(2)
        assert ep.bad_by_source.get(addr, 0) == 0
        assert link.states[1].t_position > t_a  # good packets between the junk still count
        assert link.states[2].t_position > t_b
        assert link.ids() == [1, 2]


def test_turn_rates_become_left_bank_for_ccw_omega_or_yaw_rate_in_the_rate_profile(peers):
    p = peers(1, free_port())
    with Link([f"udpout:127.0.0.1:{p.sock.getsockname()[1]}"], ORIGIN) as link:
        link.wait_for_vehicles(1, timeout=5.0)
        phi = Turns(link, TurnConfig()).send([1], [0.3], speeds=[20.0])
        r = Turns(link, TurnConfig(profile="rate")).send([1], [0.3])
        spin(link, 0.1)
    time.sleep(0.05)
    sent = [m for m in p.received if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert [m.type_mask for m in sent] == [198, 195]
    expected = math.atan(-0.3 * 20.0 / angles.GRAVITY)
    assert phi[0] == pytest.approx(expected) and phi[0] < 0
    roll, _, _ = geo.quaternion_to_euler(np.array(sent[0].q))
    assert roll == pytest.approx(expected, abs=1e-6)
    assert sent[1].body_yaw_rate == pytest.approx(-0.3) and r[0] == pytest.approx(-0.3)
    assert list(sent[1].q) == [1.0, 0.0, 0.0, 0.0]
    # Every packet the station sends takes the next sequence number (the GCS's own counter).
    from_gcs = [m.get_seq() for m in p.received if m.get_srcSystem() == 255]
    assert len(from_gcs) >= 3
    assert all((b - a) % 256 == 1 for a, b in zip(from_gcs, from_gcs[1:], strict=False))


def test_a_signing_endpoint_sends_signed_turn_commands_the_vehicle_can_verify(peers):
    from fleet.link.signing import Signing

    p = peers(1, free_port())
    key = bytes(range(32))
    with Link([f"udpout:127.0.0.1:{p.sock.getsockname()[1]}"], ORIGIN) as link:
        link.wait_for_vehicles(1, timeout=5.0)
        link.endpoints[0].sign(Signing(key, link_id=1))
        phi = Turns(link, TurnConfig()).send([1], [-0.2], speeds=[18.0])
        spin(link, 0.1)
    time.sleep(0.05)
    sent = [m for m in p.received if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert len(sent) == 1 and sent[0].get_msgbuf()[2] & mavlink.MAVLINK_IFLAG_SIGNED
    checker = mavlink.MAVLink(None)
    checker.signing.secret_key = key
    checker.signing.sign_outgoing = False
    checker.signing.allow_unsigned_callback = lambda *_: False
    (verified,) = checker.parse_buffer(sent[0].get_msgbuf())
    assert verified.get_type() == "SET_ATTITUDE_TARGET" and verified.get_signed()
    assert verified.type_mask == 198
    roll, _, _ = geo.quaternion_to_euler(np.array(verified.q))
    assert phi[0] > 0 and roll == pytest.approx(phi[0], abs=1e-6)


def test_tlog_holds_every_packet_in_and_out_and_pymavlink_reads_the_same_count(
        peers, tmp_path):
    p = peers(1, free_port())
    path = tmp_path / "session.tlog"
    with TlogWriter(path) as tlog, Link(
            [f"udpout:127.0.0.1:{p.sock.getsockname()[1]}"], ORIGIN, tlog=tlog) as link:
        link.wait_for_vehicles(1, timeout=5.0)
        Action(link).set_mode(1, "GUIDED")
        Turns(link, TurnConfig()).send([1], [0.1])
        spin(link, 0.3)
    conn = mavutil.mavlink_connection(str(path))
    msgs = []
    while (m := conn.recv_match()) is not None:
        msgs.append(m)
    assert len(msgs) == tlog.packets
    kinds = {(m.get_srcSystem(), m.get_type()) for m in msgs}
    assert {(255, "HEARTBEAT"), (255, "COMMAND_LONG"), (255, "SET_ATTITUDE_TARGET"),
            (1, "HEARTBEAT"), (1, "COMMAND_ACK"), (1, "GLOBAL_POSITION_INT")} <= kinds


def test_an_endpoint_that_cannot_be_opened_raises_link_error_naming_it():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        with pytest.raises(LinkError, match=f"udpin:127.0.0.1:{port}"):
            Link([f"udpin:127.0.0.1:{port}"], ORIGIN)
    with pytest.raises(LinkError, match="tcp:127.0.0.1"):
        Link([f"tcp:127.0.0.1:{free_port(socket.SOCK_STREAM)}"], ORIGIN)
    with pytest.raises(LinkError, match="expected udpout"):
        Link(["serial/dev/ttyUSB0"], ORIGIN)


def test_tcp_endpoint_finds_the_vehicle_and_gets_acks_over_the_stream():
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    done = threading.Event()

    def serve():
        conn, _ = server.accept()
        conn.settimeout(0.01)
        mav, parser = mavlink.MAVLink(None, 7, 1), mavlink.MAVLink(None)
        hb = mavlink.MAVLink_heartbeat_message(1, 3, 1, 12, 4, 3)
        # One write with two packets and one packet split over two writes: a byte stream.
        conn.sendall(hb.pack(mav) + hb.pack(mav))
        half = hb.pack(mav)
        conn.sendall(half[:5])
        time.sleep(0.01)
        conn.sendall(half[5:])
        while not done.is_set():
            try:
                data = conn.recv(4096)
            except TimeoutError:
                conn.sendall(hb.pack(mav))
                continue
            for m in parser.parse_buffer(data) or ():
                if m.get_type() == "COMMAND_LONG":
                    conn.sendall(mavlink.MAVLink_command_ack_message(
                        m.command, 0, 0, 0, 255, 190).pack(mav))
        conn.close()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        with Link([f"tcp:127.0.0.1:{port}"], ORIGIN) as link:
            assert link.wait_for_vehicles(1, timeout=5.0) == [7]
            assert Action(link).set_mode(7, "GUIDED").ok
            assert link.states[7].mode == "LOITER" and link.states[7].packets >= 3
            assert link.endpoints[0].bad_packets == 0
    finally:
        done.set()
        thread.join()
        server.close()


def test_heading_follows_a_vehicle_that_rebooted():
    """After a reboot time_boot_ms restarts near 0: newer headings must not be taken as old."""
    from fleet.link.state import StateUpdater, VehicleState

    updater, s = StateUpdater(geo.LocalFrame(*ORIGIN)), VehicleState(sysid=1)
    lat, lon = int(ORIGIN[0] * 1e7), int(ORIGIN[1] * 1e7)
    updater.position_fields(s, (500_000, lat, lon, 0, 100_000, 0, 0, 0, 9000), 1.0, 1.0)
    assert s.heading == pytest.approx(0.0)  # heading East
    updater.position_fields(s, (2_000, lat, lon, 0, 100_000, 0, 0, 0, 0), 2.0, 2.0)
    assert s.heading == pytest.approx(math.pi / 2)  # North, after the reboot


def test_speed_for_turn_planning_falls_back_from_airspeed_to_ground_speeds_then_zero():
    from fleet.link.snapshot import best_speeds, telemetry
    from fleet.link.state import VehicleState

    states = [VehicleState(1, airspeed=15.0, groundspeed=12.0),
              VehicleState(2, airspeed=0.0, groundspeed=12.0),
              VehicleState(3, v_east=3.0, v_north=4.0),
              VehicleState(4)]
    assert best_speeds(states).tolist() == [15.0, 12.0, 5.0, 0.0]
    assert telemetry(states, 0.0).speeds.tolist() == [15.0, 12.0, 5.0, 0.0]


def test_snapshot_carries_each_state_field_in_its_column_with_its_type():
    from fleet.link.snapshot import telemetry
    from fleet.link.state import VehicleState

    a = VehicleState(7, east=1.0, north=2.0, altitude=30.0, yaw=0.0, v_east=3.0, v_north=4.0,
                     field_value=0.5, seen_position=9.0, seen=9.5, seen_field=8.0, alive=True,
                     armed=True, custom_mode=15, landed_state=2, system_status=4,
                     wall_position=123.25, stamp_position=1_766_380_000_123_456)
    b = VehicleState(9)
    snap = telemetry([a, b], 10.0)
    assert snap.ids.tolist() == [7, 9] and snap.ids.dtype.kind == "i"
    assert snap.positions[0].tolist() == [1.0, 2.0] and snap.velocities[0].tolist() == [3.0, 4.0]
    assert snap.altitudes[0] == 30.0 and snap.headings[0] == pytest.approx(math.pi / 2)
    assert snap.values[0] == 0.5 and snap.age[0] == 1.0 and snap.heard[0] == 9.5
    assert snap.silence[0] == 0.5 and np.isnan(snap.silence[1])
    assert snap.read_at[0] == 8.0 and snap.walls[0] == 123.25
    assert snap.stamps.tolist() == [1_766_380_000_123_456, 0] and snap.stamps.dtype == np.int64
    assert snap.alive.tolist() == [True, False] and snap.armed.tolist() == [True, False]
    assert snap.modes.tolist() == [15, -1] and snap.landed.tolist() == [2, 0]
    assert snap.status.tolist() == [4, -1]
    assert np.isnan(snap.positions[1]).all() and np.isnan(snap.age[1])
    assert telemetry([], 1.0).positions.shape == (0, 2)
