"""One run of a mission, end to end: run folder, fakes, tlog, recorder, link, station, manifest.

`Flight` opens every part in order and closes them in reverse however the run ends (summary,
error, Ctrl-C or SIGTERM), so the tlog and the recording are complete up to the last packet
and run.json says how the run ended. `fly` is the whole run in one call (what `fleet run`
does); a benchmark or a notebook can hold a `Flight` open to look at its parts before they
close (the fakes still flying, the tlog flushed).
"""

from __future__ import annotations

import contextlib
import gc
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

from fleet.link.budget import command_spacing
from fleet.link.clock import VehicleClock
from fleet.link.link import Link
from fleet.link.network import Network
from fleet.link.signing import LinkSigning, load_key
from fleet.link.tlog import TlogWriter
from fleet.mission import layers
from fleet.mission.spec import Mission
from fleet.record.recorder import Recorder
from fleet.records import Event
from fleet.station.config import StationConfig
from fleet.station.fakes import FakeFleet, fake_launch
from fleet.station.manifest import MANIFEST, now_iso, run_folder, versions, write_manifest
from fleet.station.station import Station
from fleet.station.summary import Summary


class _Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C so every file is closed."""


def _on_sigterm(signum, frame):
    raise _Terminated()


class Flight:
    """A run of `mission` in a new folder under `out`, as a context manager.

    On enter: the run folder and its manifest, the fakes (when the mission uses them), the tlog,
    the recorder (unless `record` is False), the link and the station. `fly()` flies the mission.
    On exit everything is closed in reverse and the manifest says how the run ended.

    Args:
        mission: the validated mission.
        out: the folder that receives the run folder.
        viewer: also stream the recording to a live Rerun viewer.
        base_port: the fakes' first UDP port (overrides the mission's).
        record: write the Rerun recording (session.rrd).
        on_event, on_phase: passed to the Station.

    Attributes (once entered): folder, manifest, fakes (a FakeFleet or None), tlogs (id offset
    -> each network's TlogWriter), recorder (or None), link, station.
    """

    def __init__(self, mission: Mission, out: Path, *, viewer: bool = False,
                 base_port: int | None = None, record: bool = True,
                 on_event: Callable[[Event], None] | None = None,
                 on_phase: Callable[[str], None] | None = None) -> None:
        self.mission = mission
        self.out = Path(out)
        self._options = dict(viewer=viewer, base_port=base_port, record=record,
                             on_event=on_event, on_phase=on_phase)
        self.fakes = self.recorder = None
        self._stack = contextlib.ExitStack()
        self._t0 = time.monotonic()

    def __enter__(self) -> Flight:
        mission, opts = self.mission, self._options
        self.folder = run_folder(self.out, mission.name)
        self._manifest_path = self.folder / MANIFEST
        self.manifest: dict = {
            "mission": mission.name,
            "mission_file": str(mission.path) if mission.path else None,
            "mission_text": mission.text,
            "versions": versions(),
            "seeds": {"swarm": mission.swarm.seed, "sensor": mission.sensor.seed},
            "started": now_iso(), "ended": None, "status": "running",
            "files": {"recording": "session.rrd", "tlog": "session.tlog"},
        }
        # SIGTERM closes every file as Ctrl-C does; signals reach the main thread only, so a
        # flight in another thread (a Dask worker's task) leaves them to the process's owner
        self._previous = None
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGTERM, _on_sigterm)
        try:
            self._open(mission, opts)
        except BaseException as exc:
            self.__exit__(type(exc), exc, exc.__traceback__)
            raise
        return self

    def _open(self, mission: Mission, opts: dict) -> None:
        stack, v = self._stack, mission.vehicles
        launch = None
        if v.kind == "fake":
            launch = fake_launch(layers.fakes_config(mission, opts["base_port"]), self.folder)
            self.manifest["fakes"] = {"argv": list(launch.argv[1:]), "log": "fakes.log"}
            endpoints = launch.endpoints
        else:
            endpoints = layers.vehicle_endpoints(mission)
        self.manifest["endpoints"] = list(endpoints)
        nets = layers.networks(mission, list(endpoints))
        tlog_names = {n.name: tlog_name(n, len(nets)) for n in nets}
        self.manifest["networks"] = [{"name": n.name, "id_offset": n.id_offset,
                                      "endpoints": list(n.endpoints), "tlog": tlog_names[n.name]}
                                     for n in nets]
        self.manifest["files"]["tlog"] = tlog_names[nets[0].name]
        write_manifest(self._manifest_path, self.manifest)
        if launch is not None:
            self.fakes = stack.enter_context(FakeFleet(launch))
        self.tlogs = {n.id_offset: stack.enter_context(TlogWriter(self.folder
                                                                  / tlog_names[n.name]))
                      for n in nets}
        if opts["record"]:
            self.recorder = stack.enter_context(Recorder(
                self.folder / "session.rrd", layers.recorder_config(mission),
                recording_name=f"{mission.name} {self.manifest['started'][:19]}",
                viewer=opts["viewer"]))
            if self.recorder.viewer_note:
                print(self.recorder.viewer_note)
        lc = layers.link_config(mission)
        self.link = stack.enter_context(Link(
            endpoints, origin=lc.origin, tlogs=self.tlogs,
            id_offsets=[n.id_offset for n in nets for _ in n.endpoints],
            sysid_limits=[n.size for n in nets for _ in n.endpoints],
            command_spacing=command_spacing(mission.link.budget,
                                            mission.signing_key_path is not None),
            clock=VehicleClock(initial_rate=lc.clock_rate),
            policy=layers.admit_policy(mission, list(endpoints)), signing=_signing(mission)))
        expected = layers.expected_vehicles(mission, list(endpoints))
        self.station = Station(
            StationConfig.from_mission(mission, expected=expected), self.link,
            layers.controller(mission), layers.sensor(mission), layers.turn_config(mission),
            self.recorder, on_event=opts["on_event"], on_phase=opts["on_phase"],
            watchdog=self.fakes.failure if self.fakes is not None else None,
        )

    def fly(self) -> Summary:
        """Fly the mission (Station.run) and put its summary in the manifest."""
        self._t0 = time.monotonic()
        # What is alive now (the modules, the set-up) lives as long as the flight: frozen, the
        # collector's full passes leave it out. A pass over all of it takes tens of ms (60 to
        # 110 at N = 1000, bench/tick_cost.py), in the middle of whichever tick it falls on.
        gc.collect()
        gc.freeze()
        try:
            summary = self.station.run()
        finally:
            gc.unfreeze()
            self.manifest["wall_seconds"] = round(time.monotonic() - self._t0, 3)
            self.manifest["packets"] = {"tlog": sum(w.packets for w in self.tlogs.values())}
        self.manifest["status"] = "finished"
        self.manifest["summary"] = summary.as_dict()
        return summary

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self._stack.close()
        finally:
            if self._previous is not None:
                signal.signal(signal.SIGTERM, self._previous)
            if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
                self.manifest["status"] = "interrupted"
            elif exc is not None:
                self.manifest["status"] = "failed"
                self.manifest["error"] = str(exc)
            self.manifest["ended"] = now_iso()
            write_manifest(self._manifest_path, self.manifest)


def tlog_name(net: Network, networks: int) -> str:
    """The telemetry log of network `net` of `networks`: session.tlog for a single network,
    else session-<name>.tlog, each readable on its own by MAVProxy."""
    return "session.tlog" if networks == 1 else f"session-{net.name}.tlog"


def _signing(mission: Mission) -> LinkSigning | None:
    """The link's signing for `mission` (its key, whether unsigned packets are dropped), or
    None when it names no key."""
    path = mission.signing_key_path
    if path is None:
        return None
    return LinkSigning(load_key(path), require=mission.link.require_signed)


def fly(mission: Mission, out: Path, viewer: bool = False, base_port: int | None = None,
        on_event: Callable[[Event], None] | None = None) -> tuple[Path, Summary]:
    """Fly `mission`, writing a new run folder under `out`. Returns (run folder, summary).

    Raises FleetError (LinkError, MissionError) for what a user can fix; KeyboardInterrupt on
    Ctrl-C or SIGTERM after closing every file.
    """
    with Flight(mission, out, viewer=viewer, base_port=base_port, on_event=on_event) as flight:
        return flight.folder, flight.fly()

