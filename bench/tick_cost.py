"""What one control tick costs the station besides the radio, piece by piece, at N aircraft.

Deterministic and network-free: no fakes, no sockets. For each N it builds the N VehicleStates
a link holds in flight (a random swarm of the station_scale mission around its source, GUIDED,
armed, alive, positions a few milliseconds old), the station's vehicle records (SEEKING), the
mission's controller and a real Rerun recorder writing to a temporary `.rrd`, then times, over
--reps ticks each (the states moving between ticks, as they do in flight):

- telemetry: fleet.link.snapshot.telemetry, the snapshot of the alive states (Link.telemetry's
  own sort of the ids included, as it runs every tick);
- sort: Swarm._sort, the per-vehicle lifecycle pass over the snapshot (the real Swarm over a
  stand-in station holding the real Vehicle records and states);
- readings: Swarm._readings, the model sensor at the members' positions;
- controller: SwarmController.tick on the members' arrays;
- log_frame: Recorder.log_frame of the controller's frame (live mode, as `fleet run` records);
- links: link_frame of every state and Recorder.log_links of it (due every LINK_PERIOD of
  vehicle time, so every 10th tick at 20 Hz; timed here at every repetition);
- tick: Swarm.tick whole (snapshot, sort, readings, controller, the lock watch), its turn
  commands handed to a stand-in that sends nothing, then log_frame: what a tick costs before
  the commands go on the wire.

Figures are milliseconds of wall time per call, median and p99 over the repetitions, and the
median's ratio to the N = 200 one (linear scaling reads 2.5 at 500 and 5 at 1000); beside them
the same of this thread's CPU time (time.thread_time), which a loaded machine's preemption does
not inflate (its caches it still does). Garbage collection runs as in the station unless
--freeze (gc.freeze() after set-up) is given; the collector's passes during the timed calls are
counted per generation, with the longest.

    .venv/bin/python bench/tick_cost.py [--sizes 200 500 1000] [--reps 400] [--only PIECE ...]
        [--freeze] [--json FILE] [--comms RANGE]

--comms RANGE times the same under consensus (`[control] estimation = "consensus"`, each
aircraft hearing those within RANGE metres, 20 rounds a tick): what the onboard estimates the
station holds for every aircraft cost it.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fleet.link.pacing import TurnPacing  # noqa: E402
from fleet.link.protocol import PlaneMode  # noqa: E402
from fleet.link.snapshot import link_frame, telemetry  # noqa: E402
from fleet.link.state import VehicleState  # noqa: E402
from fleet.mission import layers  # noqa: E402
from fleet.mission.check import parse_mission  # noqa: E402
from fleet.record.recorder import Recorder  # noqa: E402
from fleet.station.station import StationConfig  # noqa: E402
from fleet.station.swarm import Swarm  # noqa: E402
from fleet.station.vehicle import Phase, Vehicle  # noqa: E402

PIECES = ("telemetry", "sort", "readings", "controller", "log_frame", "links", "tick")
RATE_HZ = 20.0
SPEED = 15.0  # m/s

MISSION = """
name = "tick-cost-{n}"
[field]
kind = "gaussian"
centre = [3000.0, 2000.0]
std = 1500.0
[swarm]
count = {n}
layout = "random"
radius = {radius}
seed = 1
[control]
rate_hz = 20.0
speed = 15.0
k_gamma = 0.5
{estimation}
[run]
duration = 60.0
epsilon = 1.0
[vehicles]
speedup = 1.0
altitude_step = 0.0
{comms}
"""


class Clock:
    """The link's clock, stood in: mission seconds that the bench advances tick by tick."""

    rate = 1.0

    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t


class Link:
    """The parts of fleet.link.link.Link a tick reads: its states, clock, ids and snapshot."""

    def __init__(self, states: dict[int, VehicleState]) -> None:
        self.states = states
        self.clock = Clock()
        self.endpoints: list = []  # no tlog: the tick records go nowhere

    def ids(self, alive_only: bool = True) -> list[int]:
        return sorted(i for i, s in self.states.items() if s.alive or not alive_only)

    def telemetry(self):
        return telemetry([self.states[i] for i in self.ids()], self.clock.now())


class Turns:
    """Turn commands, stood in: the tick's call is kept, nothing is sent (the pacing that the
    prediction reads the commanded turns from stays at none)."""

    def __init__(self) -> None:
        self.pacing = TurnPacing()

    def send(self, ids, omega, speeds=None, t=None, rejoining=None, **_):
        return np.zeros(len(ids))


class Station:
    """The parts of fleet.station.station.Station the swarm's tick reads."""

    def __init__(self, config, link: Link, controller, vehicles: dict[int, Vehicle]) -> None:
        self.config, self.link, self.controller = config, link, controller
        self.vehicles = vehicles
        self.admission = None  # every vehicle is SEEKING and streaming: no admission begins

    def vehicle(self, sysid: int) -> Vehicle:
        return self.vehicles[sysid]

    def note(self, *args) -> None:
        raise AssertionError(f"the bench's swarm should raise no event: {args}")


class GcWatch:
    """The garbage collector's passes while it is installed: per generation, how many and the
    longest, in milliseconds (gc.callbacks)."""

    def __init__(self) -> None:
        self.counts = [0, 0, 0]
        self.longest = [0.0, 0.0, 0.0]
        self._start = 0.0

    def __call__(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._start = time.perf_counter()
            return
        g = info["generation"]
        self.counts[g] += 1
        self.longest[g] = max(self.longest[g], 1e3 * (time.perf_counter() - self._start))

    def __enter__(self) -> GcWatch:
        gc.callbacks.append(self)
        return self

    def __exit__(self, *exc) -> None:
        gc.callbacks.remove(self)

    def line(self) -> str:
        return ", ".join(f"gen{g} x{c} (longest {m:.2f} ms)"
                         for g, (c, m) in enumerate(zip(self.counts, self.longest, strict=True)))


class World:
    """N aircraft flying the mission's start, as the link and the station hold them."""

    def __init__(self, n: int, folder: Path, comms: float | None = None) -> None:
        consensus = comms is not None
        mission = parse_mission(MISSION.format(
            n=n, radius=15.0 * math.sqrt(n),
            estimation='estimation = "consensus"' if consensus else "",
            comms=f'[comms]\nmodel = "range"\nrange = {comms}\nrounds = 20' if consensus else ""))
        positions, headings = layers.start_positions(mission)
        self.n = n
        self.positions, self.headings = positions.astype(float), headings.astype(float)
        self.states = {i + 1: self._state(i + 1) for i in range(n)}
        self.link = Link(self.states)
        self.controller = layers.controller(mission)
        config = StationConfig.from_mission(mission, expected=n)
        vehicles = {}
        for i in self.states:
            v = vehicles[i] = Vehicle(i, 0.0, phase=Phase.SEEKING, guided=True, admitted_at=-10.0)
            v.admissions = 1
        self.station = Station(config, self.link, self.controller, vehicles)
        self.swarm = Swarm(self.station, Turns(), layers.sensor(mission))
        self.recorder = Recorder(folder / f"tick-{n}.rrd", layers.recorder_config(mission),
                                 recording_name=f"tick cost {n}")
        self.t = 0.0
        self.move()

    def _state(self, sysid: int) -> VehicleState:
        return VehicleState(sysid, mode="GUIDED", custom_mode=int(PlaneMode.GUIDED), armed=True,
                            system_status=4, landed_state=2, alive=True, altitude=100.0,
                            bank=0.0, airspeed=SPEED, groundspeed=SPEED, packets=1)

    def move(self) -> None:
        """One tick of flight: every aircraft a straight 1/RATE_HZ s on, its state refreshed as
        the link's StateUpdater leaves it (positions a few ms old at the snapshot)."""
        dt = 1.0 / RATE_HZ
        self.t += dt
        self.link.clock.t = self.t
        v = SPEED * np.stack([np.cos(self.headings), np.sin(self.headings)], axis=-1)
        self.positions += v * dt
        self.headings += 0.01
        yaw = (math.pi / 2 - self.headings) % (2 * math.pi)
        stamp = int(1e6 * (1.7e9 + self.t))
        for s, (e, nn), (ve, vn), psi in zip(self.states.values(), self.positions.tolist(),
                                             v.tolist(), yaw.tolist(), strict=True):
            s.east, s.north, s.v_east, s.v_north, s.yaw = e, nn, ve, vn, psi
            s.t_position = s.t_heading = s.seen_position = s.seen = self.t - 0.004
            s.seen_heartbeat = self.t - 0.3
            s.wall_position = time.monotonic()
            s.stamp_position = stamp
            s.packets += 4

    def close(self) -> None:
        self.recorder.close()


def timed(world: World, piece: str, reps: int) -> tuple[np.ndarray, np.ndarray]:
    """Milliseconds of wall time and of this thread's CPU time of each of `reps` calls of
    `piece`, the world moving on a tick between calls (outside the timing)."""
    swarm, rec, link = world.swarm, world.recorder, world.link
    out, cpu = np.empty(reps), np.empty(reps)
    clock, cpu_clock = time.perf_counter, time.thread_time
    for k in range(reps):
        world.move()
        t = world.t
        snap = link.telemetry()
        members, _ = swarm._sort(snap, t)
        keep = np.flatnonzero(members)
        if piece == "telemetry":
            t0, c0 = clock(), cpu_clock()
            link.telemetry()
        elif piece == "sort":
            t0, c0 = clock(), cpu_clock()
            swarm._sort(snap, t)
        elif piece == "readings":
            t0, c0 = clock(), cpu_clock()
            swarm._readings(snap, members, t)
        elif piece == "controller":
            values = swarm._readings(snap, members, t)
            args = (snap.ids[keep], snap.positions[keep], snap.headings[keep],
                    snap.altitudes[keep], values)
            t0, c0 = clock(), cpu_clock()
            world.controller.tick(t, t, *args)
        elif piece == "log_frame":
            values = swarm._readings(snap, members, t)
            frame, _ = world.controller.tick(t, t, snap.ids[keep], snap.positions[keep],
                                             snap.headings[keep], snap.altitudes[keep], values)
            t0, c0 = clock(), cpu_clock()
            rec.log_frame(frame)
        elif piece == "links":
            t0, c0 = clock(), cpu_clock()
            states = [link.states[i] for i in link.ids(alive_only=False)]
            rec.log_links(link_frame(states, t))
        elif piece == "tick":
            t0, c0 = clock(), cpu_clock()
            frame, _, _ = swarm.tick(t, t, t)
            rec.log_frame(frame)
        else:
            raise ValueError(piece)
        out[k] = 1e3 * (clock() - t0)
        cpu[k] = 1e3 * (cpu_clock() - c0)
    return out, cpu


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[200, 500, 1000])
    ap.add_argument("--reps", type=int, default=400, help="timed calls per piece and size")
    ap.add_argument("--only", nargs="+", choices=PIECES, default=list(PIECES))
    ap.add_argument("--freeze", action="store_true", help="gc.freeze() after the set-up")
    ap.add_argument("--json", type=Path, help="also write the figures to this file")
    ap.add_argument("--comms", type=float, metavar="RANGE",
                    help="fly consensus: each aircraft its own m_d with those within RANGE m, "
                         "20 rounds a tick (fleet.core.onboard)")
    args = ap.parse_args(argv)
    rows: dict[str, dict[int, tuple[float, float, float, float]]] = {p: {} for p in args.only}
    collections: dict[int, GcWatch] = {}
    with tempfile.TemporaryDirectory(prefix="tick-cost-") as tmp:
        for n in args.sizes:
            world = World(n, Path(tmp), args.comms)
            try:
                for piece in args.only:
                    timed(world, piece, 20)  # warm-up: first slots, first arrows, caches
                    gc.collect()
                    if args.freeze:
                        gc.freeze()
                    with collections.setdefault(n, GcWatch()):
                        ms, cpu = timed(world, piece, args.reps)
                    if args.freeze:
                        gc.unfreeze()
                    rows[piece][n] = (float(np.median(ms)), float(np.percentile(ms, 99)),
                                      float(np.median(cpu)), float(np.percentile(cpu, 99)))
            finally:
                world.close()
    first = args.sizes[0]
    print(f"| piece | N | median ms | p99 ms | median / N={first} | CPU median ms | CPU p99 ms |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for piece, by_n in rows.items():
        for n, (med, p99, cpu_med, cpu_p99) in by_n.items():
            ratio = med / by_n[first][0] if by_n[first][0] > 0 else math.nan
            print(f"| {piece} | {n} | {med:.3f} | {p99:.3f} | {ratio:.2f} | {cpu_med:.3f} | "
                  f"{cpu_p99:.3f} |")
    for n, watch in collections.items():
        print(f"garbage collector at N = {n}, all pieces: {watch.line()}")
    if args.json is not None:
        args.json.write_text(json.dumps({p: {str(n): v for n, v in by.items()}
                                         for p, by in rows.items()}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
