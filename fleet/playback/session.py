"""One replay of a telemetry log end to end: the mission it was flown with, the recording it
rebuilds, re-streaming it as live MAVLink."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from fleet.errors import MissionError
from fleet.link.network import NETWORK_SIZE
from fleet.link.pacing import TurnPacing
from fleet.mission import layers
from fleet.mission.check import load_mission, parse_mission
from fleet.mission.files import parse_json, read_text, safe_name, shown
from fleet.mission.spec import Mission
from fleet.playback.reader import MergedReader
from fleet.playback.replayer import Recompute, Replayer, ReplaySummary
from fleet.playback.stream import Pacer, UdpStreamer
from fleet.record.config import RecorderConfig
from fleet.record.recorder import Recorder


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
        MissionError: a run folder without a readable run.json, or one whose networks are not
            what a run writes.
    """
    if len(paths) == 1 and paths[0].is_dir():
        folder = paths[0]
        networks = _networks(folder / "run.json", _manifest(folder / "run.json")) or [
            ("session.tlog", 0)]
        return [(folder / name, offset) for name, offset in networks]
    sources = []
    for k, path in enumerate(paths):
        named = {}
        if _present(path.parent / "run.json"):
            manifest = path.parent / "run.json"
            named = dict(_networks(manifest, _manifest(manifest)))
        sources.append((path, named.get(path.name, k * NETWORK_SIZE)))
    return sources


def _present(path: Path) -> bool:
    """Whether anything is at `path` (a pipe or a folder too: it is refused, not ignored)."""
    return path.exists() or path.is_symlink()


def _manifest(path: Path) -> dict:
    """run.json as a dict: a regular file under its cap, a JSON object; MissionError naming it
    otherwise."""
    data = parse_json(read_text(path, "run manifest", MissionError), f"{path}: ", MissionError)
    if not isinstance(data, dict):
        raise MissionError(f"{path}: expected a JSON object (a run's manifest), got "
                           f"{type(data).__name__}")
    return data


def _networks(path: Path, data: dict) -> list[tuple[str, int]]:
    """run.json's networks as (tlog file name in the run folder, fleet id offset); [] when it
    names none. A name is a plain file name: run.json never sends a replay outside its folder."""
    networks = data.get("networks")
    if networks is None:
        return []
    if not isinstance(networks, list):
        raise MissionError(f"{path}: networks: expected a list of {{tlog, id_offset}}, got "
                           f"{shown(networks)}")
    out = []
    for k, n in enumerate(networks):
        key = f"{path}: networks[{k}]"
        if not isinstance(n, dict):
            raise MissionError(f"{key}: expected {{tlog, id_offset}}, got {shown(n)}")
        name, offset = n.get("tlog"), n.get("id_offset")
        if not isinstance(name, str) or safe_name(name, "") != name or not name.endswith(
                ".tlog"):
            raise MissionError(f"{key}.tlog: expected a .tlog file name in the run folder, got "
                               f"{shown(name)}")
        if type(offset) is not int or not 0 <= offset <= 10**6:
            raise MissionError(f"{key}.id_offset: expected a whole number in [0, 1000000], got "
                               f"{shown(offset)}")
        out.append((name, offset))
    return out


def recorded_mission(tlog: Path, mission_file: Path | None) -> Mission | None:
    """The mission to recompute with: `mission_file`, else run.json's mission_text beside the
    tlog (or in the run folder `tlog`), else None (no run.json there). MissionError naming
    run.json and the key when it is no regular file, too large, not JSON or its fields are not
    what a run writes."""
    if mission_file is not None:
        return load_mission(mission_file)
    manifest = (tlog if tlog.is_dir() else tlog.parent) / "run.json"
    if not _present(manifest):
        return None
    data = _manifest(manifest)
    if "mission_text" not in data:
        raise MissionError(f"{manifest}: mission_text: missing; pass --mission FILE")
    text, source = data["mission_text"], data.get("mission_file")
    if not isinstance(text, str):
        raise MissionError(f"{manifest}: mission_text: expected the mission's TOML text, got "
                           f"{shown(text)}; pass --mission FILE")
    if source is not None and (not isinstance(source, str) or "\0" in source):
        raise MissionError(f"{manifest}: mission_file: expected a file name or null, got "
                           f"{shown(source)}")
    try:
        return parse_mission(text, Path(source) if source else manifest, read_key=False)
    except MissionError as exc:
        raise MissionError(f"{manifest}: mission_text: {exc}") from None


def replayer_for(recorder, mission: Mission | None, k_gamma: float | None = None,
                 profile: str | None = None) -> Replayer:
    """A Replayer logging to `recorder` that recomputes `mission`'s controller (with what-if
    k_gamma 1/s and turn profile), or only rebuilds the recording without a mission."""
    if mission is None:
        return Replayer(recorder)
    lc = layers.link_config(mission)
    sensor = None if mission.sensor.source == "vehicle" else layers.sensor(mission)
    plan = layers.link_plan(mission)
    turns = layers.turn_config(mission)
    if profile is not None:
        turns = replace(turns, profile=profile)
    pacing = TurnPacing(plan.command_step, plan.command_spacing, slack=1.0 / plan.tick_hz)
    recompute = Recompute(layers.controller(mission, k_gamma, profile), sensor, turns, pacing)
    return Replayer(recorder, origin=lc.origin, clock_rate=lc.clock_rate, recompute=recompute,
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
