"""One replay of a telemetry log end to end: the mission it was flown with, the recording it
rebuilds, re-streaming it as live MAVLink."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from fleet.errors import MissionError
from fleet.mission import layers
from fleet.mission.check import load_mission, parse_mission
from fleet.mission.spec import Mission
from fleet.record.config import RecorderConfig
from fleet.record.recorder import Recorder
from fleet.replay.reader import TlogReader
from fleet.replay.replayer import Recompute, Replayer, ReplaySummary
from fleet.replay.stream import Pacer, UdpStreamer


@dataclass(frozen=True)
class ReplayResult:
    """What a replay did: the replayer's summary, the reader (packets, bytes skipped and where)
    and how many packets were re-streamed (None when not streaming)."""

    summary: ReplaySummary
    reader: TlogReader
    streamed: int | None


def recorded_mission(tlog: Path, mission_file: Path | None) -> Mission | None:
    """The mission to recompute with: `mission_file`, else run.json's mission_text beside the
    tlog, else None."""
    if mission_file is not None:
        return load_mission(mission_file)
    manifest = tlog.parent / "run.json"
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


def replay(tlog: Path, out: Path, mission: Mission | None = None, k_gamma: float | None = None,
           profile: str | None = None, speed: float = 0.0, viewer: bool = False,
           to: tuple[str, int] | None = None) -> ReplayResult:
    """Replay `tlog` into the recording `out` at `speed` tlog seconds per wall second (0: as
    fast as possible), recomputing with `mission` when given, re-streaming the vehicles'
    packets to the UDP address `to` when given."""
    reader = TlogReader(tlog)
    reader.check()
    # A replay draws the recorder's usual trails, not the whole flight as a live run does.
    trail = RecorderConfig.trail_seconds
    config = layers.recorder_config(mission, trail) if mission else RecorderConfig()
    pacer = Pacer(speed)
    streamer = UdpStreamer(to) if to is not None else None
    with Recorder(out, config, recording_name=f"replay of {tlog}", viewer=viewer,
                  batch=speed == 0) as rec:
        if rec.viewer_note:
            print(rec.viewer_note)
        replayer = replayer_for(rec, mission, k_gamma, profile)
        try:
            for ts, msg in reader:
                pacer.wait(ts)
                if streamer is not None:
                    streamer.send(msg)
                replayer.feed(ts, msg)
        finally:
            if streamer is not None:
                streamer.close()
        summary = replayer.finish()
    return ReplayResult(summary, reader, None if streamer is None else streamer.sent)
