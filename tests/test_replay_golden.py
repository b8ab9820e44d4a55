"""A telemetry log the station wrote before the package split replays to the same commands.

tests/data/golden holds a 20 s flight of three fakes recorded by fleet at a26cb1c (session.tlog,
and run.json with its mission) and what that version's `fleet replay` made of it
(replay-before.npz: the recorded and recomputed turn rates of every vehicle at every command
tick, and the event log).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fleet.playback.session import recorded_mission, replay
from fleet.record import blueprint as bp
from fleet.record.rrd import RrdRecording

DATA = Path(__file__).resolve().parent / "data" / "golden"
# rad/s. The turn rates come out of libm and numpy's vectorised loops (atan, tan, sums), whose
# last bit depends on the CPU's vector units: on some machines 6 of 594 recorded rates differ
# from the file by 1.1e-16 (one ulp). 1e-12 allows ten thousand ulps of these |rates| < 1 and
# is still far below what a real change moves: the recorded banks are float32 quaternions
# (resolution ~6e-8), and a changed gain, sign, saturation or tick moves a rate by 1e-3 or more.
OMEGA_ATOL = 1e-12


def test_a_tlog_from_before_the_split_replays_to_the_same_commands(tmp_path):
    tlog = DATA / "session.tlog"
    out = tmp_path / "replay.rrd"
    result = replay(tlog, out, recorded_mission(tlog, None))
    before = np.load(DATA / "replay-before.npz")
    rec = RrdRecording(out)
    assert result.summary.ticks == len(before["recorded_t"])
    for label in ("recorded", "recomputed"):
        t, ids, omega = rec.vehicle_series(f"{bp.COMMANDED}/{label}")
        np.testing.assert_array_equal(t, before[f"{label}_t"])
        np.testing.assert_array_equal(ids, before[f"{label}_ids"])
        np.testing.assert_allclose(omega, before[f"{label}_omega"], rtol=0, atol=OMEGA_ATOL)
    _, texts, levels = rec.text_log()
    assert texts == before["events"].tolist()
    assert levels == before["levels"].tolist()
