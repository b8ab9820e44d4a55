"""End to end: a second MAVLink client on the machine commands the station's aircraft while they
fly the default mission. With MAVLink 2 signing on both sides its unsigned and wrongly signed
commands are refused by the fakes and counted, and the key is in no output; with
`[link] enforce_gcs = true` and no signing, its commands from another system id are ignored.
Today the fakes obeyed any sysid: DO_SET_MODE RTL, PARAM_SET ROLL_LIMIT_DEG and a forced disarm
were all carried out mid-mission."""

from __future__ import annotations

import base64
import os
import re
import socket
import threading

import pytest
from e2e_util import MISSIONS, fleet_run_watching, mission_copy
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from test_pinning_e2e import all_admitted
from test_resilience_e2e import packets

from fakes.ports import free_base_port

pytestmark = pytest.mark.e2e
M = mavlink
RTL = 11
ROUNDS = 10


class Meddler(threading.Thread):
    """Sends each fake (UDP ports `base`, `base` + 10, ...) ROUNDS rounds of three commands a
    pilot would fear: DO_SET_MODE RTL, PARAM_SET ROLL_LIMIT_DEG = 5 and a forced disarm, as
    system `sysid`: unsigned, and, if `wrong_key`, again signed with that key."""

    def __init__(self, base: int, vehicles: int, sysid: int, wrong_key: bytes | None) -> None:
        super().__init__(daemon=True)
        self.base, self.vehicles = base, vehicles
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.packers = [M.MAVLink(None, srcSystem=sysid, srcComponent=190)]
        if wrong_key is not None:
            signed = M.MAVLink(None, srcSystem=sysid, srcComponent=190)
            signed.signing.secret_key, signed.signing.sign_outgoing = wrong_key, True
            signed.signing.link_id, signed.signing.timestamp = 7, 1 << 40
            self.packers.append(signed)
        self.sent = 0
        self.stop = threading.Event()

    def messages(self, target: int) -> list:
        return [
            M.MAVLink_command_long_message(target, 1, M.MAV_CMD_DO_SET_MODE, 0,
                                           M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RTL,
                                           0, 0, 0, 0, 0),
            M.MAVLink_param_set_message(target, 1, b"ROLL_LIMIT_DEG", 5.0,
                                        M.MAV_PARAM_TYPE_REAL32),
            M.MAVLink_command_long_message(target, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                           0, 21196, 0, 0, 0, 0, 0),
        ]

    def run(self) -> None:
        for _ in range(ROUNDS):
            if self.stop.wait(0.3):
                return
            for i in range(self.vehicles):
                for packer in self.packers:
                    for msg in self.messages(i + 1):
                        self.sock.sendto(msg.pack(packer), ("127.0.0.1", self.base + 10 * i))
                        self.sent += 1


def fly_meddled(tmp_path, name: str, link: dict, sysid: int, wrong_key: bytes | None):
    base = free_base_port(5)
    mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / f"{name}.toml",
                           vehicles={"base_port": base}, link=link)
    meddler = Meddler(base, 5, sysid, wrong_key)
    try:
        run = fleet_run_watching(mission, tmp_path / "runs", all_admitted, meddler.start)
    finally:
        meddler.stop.set()
        if meddler.is_alive():
            meddler.join(timeout=5)
    return run, meddler


def refusals(run) -> dict[int, tuple[int, int, int]]:
    """sysid -> (unsigned refused, badly signed refused, ignored by SYSID_ENFORCE) from the
    fakes' log."""
    text = (run.folder / "fakes.log").read_text()
    return {int(m[1]): (int(m[2]), int(m[3]), int(m[4])) for m in re.finditer(
        r"sysid (\d+) refused (\d+) unsigned and (\d+) badly signed packets; ignored (\d+)",
        text)}


def assert_untouched(run, meddler) -> None:
    """The mission converged with every aircraft in GUIDED and armed throughout, and none of
    them answered the meddler's PARAM_SET."""
    assert meddler.sent == ROUNDS * 5 * 3 * len(meddler.packers), meddler.sent
    assert run.returncode == 0 and run.manifest["summary"]["converged"], run.stdout + run.stderr
    assert "Mode RTL" not in run.stderr and "disarmed" not in run.stderr, run.stderr
    values = [m.param_id for _, m in packets(run, "PARAM_VALUE")]
    assert "ROLL_LIMIT_DEG" not in values, values


@pytest.mark.slow
def test_signed_links_refuse_a_second_clients_unsigned_and_wrongly_signed_commands(
        tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    key = os.urandom(32)
    (tmp_path / "fleet.key").write_text(base64.b64encode(key).decode() + "\n")
    link = {"signing_key_file": "fleet.key", "require_signed": True}
    run, meddler = fly_meddled(tmp_path, "signed", link, sysid=255, wrong_key=os.urandom(32))
    assert_untouched(run, meddler)
    # Each fake refused every unsigned and every wrongly signed packet (as system 255, the
    # station's own id: only the key tells them apart).
    assert refusals(run) == {i: (ROUNDS * 3, ROUNDS * 3, 0) for i in range(1, 6)}, refusals(run)
    assert run.manifest["summary"]["unsigned_dropped"] == 0  # the fakes sign all they send
    # The key is in no output: not raw, not hex (either case), not base64.
    forms = [key, key.hex().encode(), key.hex().upper().encode(), base64.b64encode(key)]
    outputs = [p for p in run.folder.rglob("*") if p.is_file()]
    assert {p.name for p in outputs} >= {"run.json", "session.tlog", "session.rrd", "fakes.log"}
    for path in outputs:
        data = path.read_bytes()
        assert not any(form in data for form in forms), path
    for text in (run.stdout, run.stderr):
        assert not any(form.decode("latin-1") in text for form in forms)
    assert any((tmp_path / "state" / "fleet" / "signing").glob("*.timestamp"))


@pytest.mark.slow
def test_enforce_gcs_makes_the_aircraft_ignore_commands_from_other_system_ids(tmp_path):
    run, meddler = fly_meddled(tmp_path, "enforced", {"enforce_gcs": True}, sysid=77,
                               wrong_key=None)
    assert_untouched(run, meddler)
    assert "takes commands from this station only" in run.stderr, run.stderr
    assert refusals(run) == {i: (0, 0, ROUNDS * 3) for i in range(1, 6)}, refusals(run)


@pytest.mark.slow
def test_fleet_keys_install_gives_unsigned_aircraft_the_key_and_they_then_fly_signed(
        tmp_path, monkeypatch):
    """Five fakes with no key, on the ground (an armed aircraft refuses a key): `fleet keys
    install` sends SETUP_SIGNING over the unsigned link and sees each of them sign; then a
    mission that requires signing flies them to the source, and an unsigned client can no
    longer command them."""
    from e2e_util import STARTS, fleet, fleet_run
    from fakes_util import fakes

    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    made = fleet("keys", "new", "fleet.key", cwd=tmp_path)
    assert made.returncode == 0 and "fleet.key" in made.stdout, made.stderr
    assert (tmp_path / "fleet.key").stat().st_mode & 0o777 == 0o600
    starts = [f"--start={e},{n},100,45" for e, n in STARTS]
    with fakes(*starts, "--on-ground", vehicles=5, speedup=10.0) as (proc, base):
        endpoints = [f"udpout:127.0.0.1:{base + 10 * i}" for i in range(5)]
        put = fleet("keys", "install", "--key-file", "fleet.key", *endpoints, cwd=tmp_path)
        assert put.returncode == 0, put.stdout + put.stderr
        assert put.stdout.count("signs with it") == 5, put.stdout
        again = fleet("keys", "install", "--key-file", "fleet.key", "--timeout", "2",
                      *endpoints, cwd=tmp_path)
        assert again.returncode == 3 and "--current-key-file" in again.stderr, again.stderr
        mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / "keyed.toml",
                               vehicles={"kind": "endpoints", "endpoints": endpoints,
                                         "speedup": 10.0, "wait": 10.0},
                               link={"signing_key_file": "fleet.key", "require_signed": True})
        run = fleet_run(mission, tmp_path / "runs")
    assert run.returncode == 0 and run.manifest["summary"]["converged"], run.stdout + run.stderr
    key = bytes.fromhex((tmp_path / "fleet.key").read_text().strip())
    for text in (made.stdout, put.stdout, run.stdout, run.stderr, proc.stderr.read()):
        assert key.hex() not in text.lower()


@pytest.mark.slow
def test_enforce_gcs_locks_an_ardupilot_47_by_its_new_parameter_names(tmp_path):
    """ArduPilot 4.7 names the GCS id MAV_GCS_SYSID and the enforcement bit 0 of MAV_OPTIONS;
    the station finds which names the aircraft has and locks it all the same."""
    from e2e_util import STARTS, fleet_run_watching
    from fakes_util import fakes

    starts = [f"--start={e},{n},100,45" for e, n in STARTS]
    with fakes(*starts, "--param-names", "4.7", vehicles=5, speedup=10.0) as (_, base):
        mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / "new.toml",
                               vehicles={"kind": "endpoints", "speedup": 10.0, "wait": 10.0,
                                         "endpoints": [f"udpout:127.0.0.1:{base + 10 * i}"
                                                       for i in range(5)]},
                               link={"enforce_gcs": True})
        meddler = Meddler(base, 5, 77, None)
        try:
            run = fleet_run_watching(mission, tmp_path / "runs", all_admitted, meddler.start)
        finally:
            meddler.stop.set()
            meddler.join(timeout=5)
    assert run.stderr.count("only (MAV_GCS_SYSID = 255, MAV_OPTIONS = 1)") == 5, run.stderr
    assert run.manifest["summary"]["rejected"] == 0, run.stdout  # absent names are no refusals
    assert_untouched(run, meddler)
