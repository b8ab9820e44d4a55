"""One replay of a telemetry log end to end: the mission it was flown with, the recording it
rebuilds, re-streaming it as live MAVLink."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from fleet.errors import MissionError
from fleet.link.network import NETWORK_SIZE
from fleet.mission import layers
from fleet.mission.check import load_mission, parse_mission
from fleet.mission.spec import Mission
from fleet.record.config import RecorderConfig
from fleet.record.recorder import Recorder
from fleet.replay.reader import MergedReader
from fleet.replay.replayer import Recompute, Replayer, ReplaySummary
from fleet.replay.stream import Pacer, UdpStreamer


@dataclass(frozen=True)
class ReplayResult:
    """What a replay did: the replayer's summary, the reader (packets, bytes skipped and where)
    and how many packets were re-streamed (None when not streaming)."""

    summary: ReplaySummary
    reader: MergedReader
    streamed: int | None


def log_sources(paths: list[Path]) -> list[tuple[Path, int]]:
    """The telemetry logs to replay as one swarm, each with its network's id offset
    (fleet.link.network): a run folder's every network, from its run.json; tlogs, each at the
    offset its run.json names, else (another station's logs) network k at k x NETWORK_SIZE.

    Raises:
        MissionError: a run folder without a readable run.json.
    """
    if len(paths) == 1 and paths[0].is_dir():
        folder = paths[0]
        networks = _manifest(folder / "run.json").get("networks") or [
            {"tlog": "session.tlog", "id_offset": 0}]
        return [(folder / n["tlog"], int(n["id_offset"])) for n in networks]
    sources = []
    for k, path in enumerate(paths):
        named = {}
        if (path.parent / "run.json").is_file():
            named = {n["tlog"]: int(n["id_offset"]) for n in
                     _manifest(path.parent / "run.json").get("networks", [])}
        sources.append((path, named.get(path.name, k * NETWORK_SIZE)))
    return sources


def _manifest(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise MissionError(f"{path}: not a readable run manifest ({exc})") from None
    if not isinstance(data, dict):
        raise MissionError(f"{path}: not a run manifest (expected a JSON object)")
    return data


def recorded_mission(tlog: Path, mission_file: Path | None) -> Mission | None:
    """The mission to recompute with: `mission_file`, else run.json's mission_text beside the
    tlog (or in the run folder `tlog`), else None."""
    if mission_file is not None:
        return load_mission(mission_file)
    manifest = (tlog if tlog.is_dir() else tlog.parent) / "run.json"
    if not manifest.is_file():
        return None
    try:
        data = json.loads(manifest.read_text())
        text = data["mission_text"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise MissionError(f"{manifest}: no readable mission_text ({exc}); "
                           "pass --mission FILE") from None
    source = data.get("mission_file")
    return parse_mission(text, Path(source) if source else manifest, read_key=False)


def replayer_for(recorder, mission: Mission | None, k_gamma: float | None = None,
                 profile: str | None = None) -> Replayer:
    """A Replayer logging to `recorder` that recomputes `mission`'s controller (with what-if
    k_gamma 1/s and turn profile), or only rebuilds the recording without a mission."""
    if mission is None:
        return Replayer(recorder)
    lc = layers.link_config(mission)
    sensor = None if mission.sensor.source == "vehicle" else layers.sensor(mission)
    return Replayer(recorder, origin=lc.origin, clock_rate=lc.clock_rate,
                    recompute=Recompute(layers.controller(mission, k_gamma, profile), sensor),
                    policy=layers.admit_policy(mission, []))


def replay(tlog: Path | list[Path], out: Path, mission: Mission | None = None,
           k_gamma: float | None = None, profile: str | None = None, speed: float = 0.0,
           viewer: bool = False, to: tuple[str, int] | None = None) -> ReplayResult:
    """Replay `tlog` (a tlog, a run folder, or several networks' tlogs: see `log_sources`) into
    the recording `out` at `speed` tlog seconds per wall second (0: as fast as possible),
    recomputing with `mission` when given, re-streaming the vehicles' packets to the UDP
    address `to` when given (one network's only: the system ids of two would collide)."""
    sources = log_sources(tlog if isinstance(tlog, list) else [Path(tlog)])
    if to is not None and len(sources) > 1:
        raise MissionError(f"--to re-streams one network; {len(sources)} were given (their "
                           "system ids would collide): replay one network's tlog")
    reader = MergedReader(sources)
    reader.check()
    # A replay draws the recorder's usual trails, not the whole flight as a live run does.
    trail = RecorderConfig.trail_seconds
    config = layers.recorder_config(mission, trail) if mission else RecorderConfig()
    pacer = Pacer(speed)
    streamer = UdpStreamer(to) if to is not None else None
    with Recorder(out, config, recording_name=f"replay of {sources[0][0].parent}", viewer=viewer,
                  batch=speed == 0) as rec:
        if rec.viewer_note:
            print(rec.viewer_note)
        replayer = replayer_for(rec, mission, k_gamma, profile)
        try:
            for ts, msg, offset in reader:
                pacer.wait(ts)
                if streamer is not None:
                    streamer.send(msg)
                replayer.feed(ts, msg, offset)
        finally:
            if streamer is not None:
                streamer.close()
        summary = replayer.finish()
    return ReplayResult(summary, reader, None if streamer is None else streamer.sent)
