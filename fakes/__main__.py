"""`python -m fakes`: N fake ArduPlane aircraft over MAVLink/UDP, like N SITL instances.

Vehicle i (0-based) listens on UDP base_port + 10 i as system i + 1, component 1, and answers
whoever last spoke to it; with --gcs HOST:PORT every vehicle sends there instead. Prints
`fakes: ready <N> vehicles` once every socket is bound; SIGINT/SIGTERM exit cleanly with 0.
More vehicles than --network-size fly as several MAVLink networks, one process each
(fakes.networks): vehicle i is then system id i + 1 - K size of network K.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import signal
import sys
from pathlib import Path

import numpy as np

from fakes import networks
from fakes import options as opt
from fakes import params as P
from fakes.server import Config, Server
from fakes.signing import read_key

CMAC = "-35.363261,149.165230,584"
MAX_VEHICLES = 254  # a network's: MAVLink system ids are 1..255 and 255 is the station's
MAX_FLEET = 5000  # over every network


def _floats(text: str, n: int, what: str) -> tuple[float, ...]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != n:
        raise argparse.ArgumentTypeError(f"{what} wants {n} comma-separated numbers, got {text!r}")
    return values


def _gcs(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit():
        raise argparse.ArgumentTypeError(f"--gcs wants HOST:PORT, got {text!r}")
    return host, int(port)


def _field(text: str) -> dict:
    if text.startswith("@"):
        try:
            text = Path(text[1:]).read_text()
        except OSError as exc:
            raise argparse.ArgumentTypeError(f"--field {text}: {exc.strerror}") from None
    try:
        spec = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"--field wants a JSON object: {exc}") from None
    if not isinstance(spec, dict):
        raise argparse.ArgumentTypeError(
            "--field wants a JSON object such as {\"model\": \"gaussian\", \"peak\": 1, "
            "\"centre\": [0, 0], \"covariance\": [[100, 0], [0, 100]]}")
    return spec


class _Parser(argparse.ArgumentParser):
    """argparse, with a bad argument said in one line (the usage is --help's)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="python -m fakes", description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=1, help="number of aircraft N")
    ap.add_argument("--network-size", type=int, default=networks.NETWORK_SIZE,
                    help="aircraft a MAVLink network at most (1..254, default 250); more "
                    "aircraft fly as several networks, one process each")
    ap.add_argument("--network", type=int, help=argparse.SUPPRESS)  # a child: network K only
    ap.add_argument("--base-port", type=int, default=14550, help="UDP port of vehicle 0")
    ap.add_argument("--gcs", type=_gcs, help="HOST:PORT every vehicle sends to")
    ap.add_argument("--bind", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    ap.add_argument("--speedup", type=float, default=1.0, help="sim seconds per wall second")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--home", type=lambda s: _floats(s, 3, "--home"), default=_floats(CMAC, 3, ""),
                    help="LAT,LON,ALT of home (default SITL CMAC)")
    ap.add_argument("--start", type=lambda s: _floats(s, 4, "--start"), action="append",
                    help="E,N,ALT,HDG of one vehicle: metres from home, metres above home, "
                         "degrees clockwise from North (repeat once per vehicle)")
    ap.add_argument("--layout", choices=("circle", "random"), default="circle")
    ap.add_argument("--spacing", type=float, default=150.0,
                    help="metres between neighbours of the layout (default 150)")
    ap.add_argument("--airspeed", type=float, default=15.0, help="m/s (AIRSPEED_CRUISE)")
    ap.add_argument("--roll-limit", type=float, default=45.0, help="degrees (ROLL_LIMIT_DEG)")
    ap.add_argument("--roll-tau", type=float, default=0.3, help="bank time constant, s (0: ideal)")
    ap.add_argument("--wind", type=lambda s: _floats(s, 2, "--wind"), default=(0.0, 0.0),
                    help="E,N wind velocity, m/s (sets SIM_WIND_SPD and SIM_WIND_DIR)")
    ap.add_argument("--gust", type=float, default=0.0,
                    help="gusts: standard deviation of each horizontal wind component, m/s "
                    "(SIM_WIND_TURB)")
    ap.add_argument("--gust-tau", type=float, default=10.0,
                    help="the gusts' time constant, s (a first-order Dryden form; default 10)")
    ap.add_argument("--wind-turn", type=float, default=0.0,
                    help="degrees a second the wind's direction veers (negative: backs)")
    ap.add_argument("--field", type=_field,
                    help="the field the vehicle-side sensor reads: a JSON description "
                    "(fleet.core.fields.describe), or @FILE holding one")
    ap.add_argument("--field-noise", type=float, default=0.0, help="sensor noise std")
    opt.add_fault_arguments(ap)
    ap.add_argument("--no-guided-slew", action="store_true",
                    help="answer UNSUPPORTED to MAV_CMD_GUIDED_CHANGE_SPEED/ALTITUDE/HEADING, as "
                    "ArduPlane built without AP_PLANE_OFFBOARD_GUIDED_SLEW_ENABLED does")
    ap.add_argument("--profile", choices=("ardupilot", "rate"), default="ardupilot")
    ap.add_argument("--on-ground", action="store_true",
                    help="start disarmed on the ground in MANUAL, as SITL does")
    ap.add_argument("--signing-key-file", metavar="FILE",
                    help="sign with this MAVLink 2 key (64 hex digits or base64) and carry "
                    "out only packets signed with it, as ArduPilot does once a key is set")
    ap.add_argument("--sysid-enforce", action="store_true",
                    help="start with GCS sysid enforcement on: only packets from the GCS "
                    "system id (255) are carried out")
    ap.add_argument("--param-names", choices=sorted(P.GENERATIONS), default="4.5",
                    help="ArduPilot's names for the GCS system id and its enforcement: 4.5 "
                    "SYSID_MYGCS, SYSID_ENFORCE; 4.7 MAV_GCS_SYSID, MAV_OPTIONS bit 0")
    ap.add_argument("--log-level", default="WARNING")
    return ap


def layout(n: int, kind: str, seed: int, spacing: float) -> np.ndarray:
    """(n, 4) start rows (E, N, ALT, HDG): distinct altitudes 100 + 10 i m above home."""
    rng = np.random.default_rng(seed)
    if kind == "circle":
        radius = max(spacing * n / (2 * math.pi), spacing) if n > 1 else 0.0
        angle = 2 * math.pi * np.arange(n) / max(n, 1)
        east, north = radius * np.sin(angle), radius * np.cos(angle)
        heading = (np.degrees(angle) + 90.0) % 360.0
    else:
        half = spacing * math.sqrt(n)
        east, north = rng.uniform(-half, half, n), rng.uniform(-half, half, n)
        heading = rng.uniform(0.0, 360.0, n)
    return np.column_stack([east, north, 100.0 + 10.0 * np.arange(n), heading])


def config(args: argparse.Namespace) -> Config:
    ap = parser()
    if not 1 <= args.vehicles <= MAX_FLEET:
        ap.error(f"--vehicles must be 1..{MAX_FLEET}")
    if not 1 <= args.network_size <= MAX_VEHICLES:
        ap.error(f"--network-size must be 1..{MAX_VEHICLES}: MAVLink system ids are 1..255 and "
                 "255 is the ground station's")
    if args.vehicles > args.network_size and args.network is None:
        ap.error(f"{args.vehicles} vehicles fly as several networks of at most "
                 f"{args.network_size}: run them with main()")
    if args.speedup <= 0:
        ap.error("--speedup must be positive")
    if args.gust < 0 or not args.gust_tau > 0:
        ap.error("--gust must be >= 0 and --gust-tau positive")
    if args.start:
        if len(args.start) != args.vehicles:
            ap.error(f"--start given {len(args.start)} times for {args.vehicles} vehicles")
        starts = np.array(args.start, dtype=float)
    else:
        starts = layout(args.vehicles, args.layout, args.seed, args.spacing)
    if args.base_port + 10 * (args.vehicles - 1) > 65535:
        ap.error("--base-port + 10 (N - 1) exceeds 65535")
    offset, count = 0, args.vehicles
    if args.network is not None:
        parts = networks.split(args.vehicles, args.network_size)
        if not 0 <= args.network < len(parts):
            ap.error(f"--network must be 0..{len(parts) - 1}")
        offset, count = parts[args.network]
        starts = starts[offset:offset + count]
    key = None
    if args.signing_key_file:
        try:
            key = read_key(args.signing_key_file)
        except ValueError as exc:
            ap.error(f"--signing-key-file {exc}")
    gcs = args.gcs
    if gcs is not None and args.network:  # each network its own ground-station port
        gcs = (gcs[0], gcs[1] + 10 * offset)

    def mine(specs) -> tuple:
        return networks.keep(specs, offset, count)

    return Config(starts=starts, base_port=args.base_port + 10 * offset, bind=args.bind, gcs=gcs,
                  home=tuple(args.home), speedup=args.speedup,
                  seed=args.seed + (args.network or 0),
                  airspeed=args.airspeed, roll_limit_deg=args.roll_limit, roll_tau=args.roll_tau,
                  wind=tuple(args.wind), gust=args.gust, gust_tau=args.gust_tau,
                  wind_turn=args.wind_turn, field_spec=args.field, field_noise=args.field_noise,
                  faults=mine(args.fault), rejects=mine(args.reject),
                  switches=mine(args.mode_at), texts=mine(args.text),
                  reboots=mine(args.reboot), power_ons=mine(args.power_on),
                  wilds=mine(args.wild), disarms=mine(args.disarm),
                  statuses=mine(args.status), landings=mine(args.landed),
                  links=mine(args.link), radio=args.radio, profile=args.profile,
                  on_ground=args.on_ground, guided_slew=not args.no_guided_slew,
                  signing_key=key, sysid_enforce=args.sysid_enforce,
                  param_names=args.param_names)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser().parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="fakes: %(message)s")
    if args.network is None and args.vehicles > args.network_size:
        config(parser().parse_args([*argv, "--network", "0"]))  # a bad argument fails here, once
        return networks.run_networks(argv, args.vehicles, args.network_size)
    server = Server(config(args))
    try:
        server.open()
    except OSError as exc:
        print(f"fakes: cannot bind UDP ports from {args.base_port}: {exc}", file=sys.stderr)
        return 2

    def stop(signum, frame):
        server.stop()

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    print(f"fakes: ready {server.fleet.n} vehicles", flush=True)
    try:
        server.run()
    finally:
        violations = sum(v.violations for v in server.vehicles)
        log = logging.getLogger("fakes")
        log.info("stopped at t=%.1f s: %d packets sent, %d garbage datagrams, %d attitude "
                 "violations", server.t, server.sent, server.garbage, violations)
        if server.links.overflowed:
            log.warning("%d datagrams dropped by full radio buffers", server.links.overflowed)
        for line in server.refusals():
            log.warning("%s", line)
        server.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
