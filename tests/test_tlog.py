"""fleet.tlog: MAVProxy-format telemetry logs that pymavlink reads back."""

import struct
import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.link.tlog import TlogWriter


def _packets(n):
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    for i in range(n):
        if i % 2:
            yield mavlink.MAVLink_heartbeat_message(1, 3, 129, 15, 4, 3).pack(mav)
        else:
            yield mavlink.MAVLink_global_position_int_message(
                i, 473977420, 85455940, 100000, 50000, 100, -200, 0, 9000).pack(mav)


def test_pymavlink_reads_back_every_packet_with_its_timestamp(tmp_path):
    path = tmp_path / "s.tlog"
    t0 = 1_700_000_000.25
    with TlogWriter(path) as w:
        for i, pkt in enumerate(_packets(50)):
            w.write(pkt, timestamp=t0 + i * 0.1)
    assert w.packets == 50 and w.closed
    conn = mavutil.mavlink_connection(str(path))
    msgs = []
    while (m := conn.recv_match()) is not None:
        msgs.append(m)
    assert len(msgs) == 50
    assert [m.get_type() for m in msgs[:2]] == ["GLOBAL_POSITION_INT", "HEARTBEAT"]
    assert abs(msgs[10]._timestamp - (t0 + 1.0)) < 1e-5


def test_each_record_is_a_big_endian_microsecond_stamp_then_the_raw_packet(tmp_path):
    path = tmp_path / "s.tlog"
    pkt = next(_packets(1))
    with TlogWriter(path) as w:
        w.write(pkt, timestamp=2.0)
    data = path.read_bytes()
    assert struct.unpack(">Q", data[:8])[0] == 2_000_000
    assert data[8:] == pkt


def test_packets_reach_the_file_within_the_flush_interval_without_close(tmp_path):
    path = tmp_path / "s.tlog"
    w = TlogWriter(path, flush_interval=0.05)
    pkt = next(_packets(1))
    w.write(pkt)
    time.sleep(0.06)
    w.write(pkt)
    assert path.stat().st_size == 2 * (8 + len(pkt))
    w.close()
    w.close()


def test_a_busy_writer_reaches_the_file_before_the_interval_and_close_writes_the_rest(tmp_path):
    path = tmp_path / "busy.tlog"
    w = TlogWriter(path, flush_interval=3600.0)
    pkt = next(_packets(1))
    for _ in range(5000):  # more records than the writer holds back
        w.write(pkt, timestamp=1.0)
    assert path.stat().st_size >= 4096 * (8 + len(pkt))
    w.close()
    assert path.stat().st_size == 5000 * (8 + len(pkt))
