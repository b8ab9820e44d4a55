"""The tlog reader and the replayer on synthetic logs written with pymavlink's encoders."""

from __future__ import annotations

import math
import struct

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet import angles
from fleet.link import geo
from fleet.playback.reader import TlogReader
from fleet.playback.replayer import Replayer, decode_turn_rates
from fleet.record import blueprint as bp
from fleet.record.recorder import Recorder
from fleet.record.rrd import RrdRecording

HOME = (-35.363261, 149.165230)
T0 = 1_700_000_000.0


def _record(ts: float, data: bytes) -> bytes:
    return struct.pack(">Q", int(ts * 1e6)) + data


def _flight(seconds: float, silent: tuple[int, float, float] | None = None) -> bytes:
    """Three vehicles at speed-up 1: heartbeats 1 Hz, positions 10 Hz; `silent` = (sysid,
    from, to) seconds without any packet from that vehicle."""
    frame = geo.LocalFrame(*HOME)
    codecs = {i: mavlink.MAVLink(None, srcSystem=i, srcComponent=1) for i in (1, 2, 3)}
    out = bytearray()
    for k in range(int(seconds * 10)):
        t = k * 0.1
        for i, mav in codecs.items():
            if silent and i == silent[0] and silent[1] <= t < silent[2]:
                continue
            if k % 10 == 0:
                out += _record(T0 + t, mavlink.MAVLink_heartbeat_message(
                    1, 3, 129, 15, 4, 3).pack(mav))
            lat, lon = frame.to_geodetic(100.0 * i + 15.0 * t, 50.0 * i)
            out += _record(T0 + t, mavlink.MAVLink_global_position_int_message(
                int(t * 1000), int(lat * 1e7), int(lon * 1e7), 0, 100000, 0, 1500, 0,
                9000).pack(mav))
    return bytes(out)


def test_a_silent_vehicle_is_lost_after_3_s_and_back_with_its_next_heartbeat(tmp_path):
    tlog = tmp_path / "gap.tlog"
    tlog.write_bytes(_flight(20.0, silent=(2, 5.05, 11.0)))
    with Recorder(tmp_path / "gap.rrd", recording_name="gap") as rec:
        replayer = Replayer(rec)
        for ts, msg in TlogReader(tlog):
            replayer.feed(ts, msg)
        summary = replayer.finish()
    assert summary.vehicles == [1, 2, 3] and summary.ticks == 0
    rrd = RrdRecording(tmp_path / "gap.rrd")
    times, texts, levels = rrd.text_log()
    # Times from the first packet (the replay's t = 0 is its first sampled frame).
    start = next(t for t, x in zip(times, texts, strict=True) if "vehicle 1 joined" in x)
    lost = [t - start for t, x in zip(times, texts, strict=True) if "vehicle 2 lost" in x]
    back = [t - start for t, x in zip(times, texts, strict=True) if "vehicle 2 back" in x]
    # Last heartbeat at 5 s: lost once 3 s have passed (checked every 50 ms), back at 11 s.
    assert len(lost) == 1 and 8.0 <= lost[0] <= 8.15
    assert len(back) == 1 and abs(back[0] - 11.0) < 0.05
    lost, back = lost[0] + start, back[0] + start
    t_alive, ids, alive = rrd.vehicle_series(bp.ALIVE)
    column = alive[:, list(ids).index(2)]
    assert np.all(column[(t_alive > lost) & (t_alive < back)] == 0.0)
    assert column[t_alive >= back][0] == 1.0 and column[-1] == 1.0
    # Frames sampled at 10 Hz hold the fresh vehicles only: 2 leaves them 1 s after its last
    # position and rejoins with its first new one.
    t_pos, class_ids = rrd.class_ids()
    gap = [i for t, i in zip(t_pos, class_ids, strict=True) if 6.2 < t - start < 10.9]
    assert gap and all(sorted(i) == [1, 3] for i in gap)
    # Positions about the first one reported (no mission): v1 starts at the origin (and has
    # flown at most 0.2 s at 15 m/s by the first frame); the others keep their offsets (up to
    # one 0.1 s step at 15 m/s: a frame may fall between two vehicles' packets).
    _, positions = rrd.points()
    assert np.linalg.norm(positions[0][0]) < 3.0
    np.testing.assert_allclose(positions[0][1] - positions[0][0], [100.0, 50.0], atol=1.6)


def test_turn_commands_decode_back_to_the_rates_the_link_encoded():
    omega = np.array([0.3, -0.2, 0.0, 0.65])
    speeds = np.array([15.0, 18.0, 15.0, 14.0])
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    bank = angles.bank_for_yaw_rate(geo.omega_to_yaw_rate(omega), speeds, math.radians(45.0))
    w, x = geo.roll_quaternion(bank)
    msgs = [gcs.decode(bytearray(mavlink.MAVLink_set_attitude_target_message(
        0, i + 1, 1, 198, [w[i], x[i], 0, 0], 0, 0, 0, 0).pack(gcs))) for i in range(4)]
    np.testing.assert_allclose(decode_turn_rates(msgs, speeds), omega, atol=1e-6)
    rate = [gcs.decode(bytearray(mavlink.MAVLink_set_attitude_target_message(
        0, 1, 1, 195, [1, 0, 0, 0], 0, 0, float(-w), 0).pack(gcs))) for w in omega]
    np.testing.assert_allclose(decode_turn_rates(rate, np.zeros(4)), omega, atol=1e-6)
    # A bank with no known airspeed has no turn rate.
    assert np.isnan(decode_turn_rates(msgs[:1], np.array([0.0]))[0])


def test_the_reader_frames_mavlink_1_and_skips_unknown_ids_only_where_records_follow(tmp_path):
    v1 = mavlink.MAVLink(None, srcSystem=7, srcComponent=1)
    v1.WIRE_PROTOCOL_VERSION = "1.0"
    hb1 = mavlink.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3).pack(v1, force_mavlink1=True)
    v2 = mavlink.MAVLink(None, srcSystem=8, srcComponent=1)
    hb2 = mavlink.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3).pack(v2)
    unknown = bytearray(hb2)
    unknown[7:10] = (0x11, 0x22, 0x33)  # a message id this dialect lacks (CRC unchecked)
    path = tmp_path / "mixed.tlog"
    path.write_bytes(_record(T0, hb1) + _record(T0 + 1, bytes(unknown)) + _record(T0 + 2, hb2))
    reader = TlogReader(path)
    got = [(ts, m.get_srcSystem()) for ts, m in reader]
    assert got == [(T0, 7), (T0 + 2, 8)]
    assert reader.unknown == 1 and reader.skipped_bytes == 0 and reader.bad_packets == 0
