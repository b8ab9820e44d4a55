"""End to end: a second MAVLink client on the machine claims a flying vehicle's system id, or
poses as a new vehicle."""

from __future__ import annotations

import socket
import threading

import pytest
from e2e_util import MISSIONS, STARTS, fleet_run_watching, mission_copy
from fakes_util import fakes, free_base_port
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.link.geo import LocalFrame

pytestmark = pytest.mark.e2e
HOME = (-35.363261, 149.165230)
GUIDED = 15


class Forger(threading.Thread):
    """Sends, from its own socket on 127.0.0.1, heartbeats (GUIDED, armed) and positions at
    (-3000, -3000) m as vehicle `sysid` to the station's `port` (set before it starts), 20 a
    second after `delay` wall seconds; counts the station's packets that reach it."""

    def __init__(self, port: int, sysid: int, delay: float) -> None:
        super().__init__(daemon=True)
        self.port, self.delay = port, delay
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.parser = mavlink.MAVLink(None)
        self.received: list[str] = []
        self.sent = 0
        self.stop = threading.Event()

    def run(self) -> None:
        if self.stop.wait(self.delay):
            return
        lat, lon = LocalFrame(*HOME).to_geodetic(-3000.0, -3000.0)
        base_mode = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                     | mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        ms = 0
        while not self.stop.is_set():
            ms += 50
            for msg in (self.mav.heartbeat_encode(mavlink.MAV_TYPE_FIXED_WING,
                                                  mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                  base_mode, GUIDED, mavlink.MAV_STATE_ACTIVE),
                        self.mav.global_position_int_encode(
                            ms, int(lat * 1e7), int(lon * 1e7), 684000, 100000, 0, 0, 0, 0)):
                try:
                    self.sock.sendto(msg.pack(self.mav), ("127.0.0.1", self.port))
                except OSError:  # nobody listens yet (ICMP port unreachable)
                    continue
                self.sent += 1
            try:
                data = self.sock.recv(65536)
            except (TimeoutError, OSError):
                continue
            for m in self.parser.parse_buffer(data) or []:
                self.received.append(m.get_type())


def all_admitted(lines: list[str]) -> bool:
    """The station's log says all five vehicles were admitted: the mission is flying."""
    return sum(" admitted after " in line for line in lines) >= 5


def fly_on_shared_port(tmp_path, name: str, client, cue=all_admitted, speedup: float = 10.0,
                       timeout: float = 240.0, **vehicles):
    """Fly the default mission on one shared udpin: port that the five fakes (at `speedup`)
    send to, with `client` (a thread with a `port` to send to and a `stop` event) started on
    `cue` (see fleet_run_watching; by default once every vehicle is admitted)."""
    port = free_base_port(1)  # this worker's own range: no other socket takes it meanwhile
    starts = [f"--start={e},{n},100,45" for e, n in STARTS]
    with fakes(*starts, "--gcs", f"127.0.0.1:{port}", vehicles=5, speedup=speedup):
        mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / f"{name}.toml",
                               vehicles={"kind": "endpoints", "wait": 10.0, "speedup": speedup,
                                         "endpoints": [f"udpin:127.0.0.1:{port}"], **vehicles})
        client.port = port
        try:
            return fleet_run_watching(mission, tmp_path / "runs", cue, client.start, timeout)
        finally:
            client.stop.set()
            if client.is_alive():
                client.join(timeout=5)


@pytest.mark.slow
def test_a_forger_claiming_a_vehicles_id_gets_no_commands_and_no_say(tmp_path):
    """Today heartbeats for vehicle 3 from another address moved its route: the forger got
    most of vehicle 3's turn commands and its positions 4 km off pulled the swarm away,
    unlogged. Now vehicle 3 stays pinned to its own address: the forger receives no command,
    its packets are counted and named once, and the swarm reaches the source."""
    forger = Forger(0, sysid=3, delay=0.0)
    run = fly_on_shared_port(tmp_path, "pinned", forger)
    assert run.returncode == 0, run.stdout + run.stderr
    assert forger.sent > 100
    summary = run.manifest["summary"]
    assert summary["converged"], run.stdout
    assert set(forger.received) <= {"HEARTBEAT"}  # the GCS heartbeat goes to every peer
    assert summary["foreign"]["3"] >= forger.sent // 2, summary["foreign"]
    host, fport = forger.sock.getsockname()
    assert run.stderr.count(f"packets for vehicle 3 from {host}:{fport}") == 1, run.stderr


@pytest.mark.slow
def test_a_forged_new_vehicle_is_refused_and_counted(tmp_path):
    """Today a HEARTBEAT (GUIDED, armed) and positions from sysid 42 made "vehicle 42 joined":
    it got turn commands and pulled the swarm 1.4 km off. Now the mission names its vehicles
    (here [vehicles] sysids, from the first packet on) and the shared port carries five:
    vehicle 42 is refused once, by name, its packets are counted and it gets no command."""
    forger = Forger(0, sysid=42, delay=0.0)
    run = fly_on_shared_port(tmp_path, "named", forger, cue=None, sysids=[1, 2, 3, 4, 5])
    assert run.returncode == 0, run.stdout + run.stderr
    summary = run.manifest["summary"]
    assert summary["converged"] and summary["vehicles"] == [1, 2, 3, 4, 5], run.stdout
    assert set(forger.received) <= {"HEARTBEAT"}
    assert summary["strays"]["42"] >= forger.sent // 2, summary["strays"]
    assert run.stderr.count("vehicle 42 on udpin:") == 1, run.stderr
    assert "refused (not named by the mission)" in run.stderr
    assert "vehicle 42 joined" not in run.stderr
