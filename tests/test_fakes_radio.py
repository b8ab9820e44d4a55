"""The fakes' radio model (fakes.impair): a byte rate per link or per shared network, queueing
delay, and drops when the buffer is full."""

from __future__ import annotations

import numpy as np
import pytest

from fakes.impair import Channel, Impairment, Links, LinkSpec


def test_a_channel_sends_datagrams_one_after_another_at_its_rate():
    ch = Channel(rate=1000.0, queue=500.0)
    # Three 100-byte datagrams at once: 0.1 s each on the air, back to back.
    assert [ch.through(0.0, 100) for _ in range(3)] == pytest.approx([0.1, 0.2, 0.3])
    # Later, the channel is idle again: no wait.
    assert ch.through(5.0, 100) == pytest.approx(5.1)


def test_a_full_buffer_drops_what_does_not_fit_and_counts_it():
    ch = Channel(rate=1000.0, queue=250.0)
    sent = [ch.through(0.0, 100) for _ in range(4)]
    assert sent[:2] == pytest.approx([0.1, 0.2]) and sent[2:] == [None, None]
    assert ch.dropped == 2
    assert Channel(rate=1000.0).queue == 1000.0  # one second's worth by default


def test_a_rate_limited_link_delays_by_the_queue_and_delivers_in_order():
    links = Links([LinkSpec(1, "down", Impairment(rate=1000.0))], 2, np.random.default_rng(0))
    assert links.impaired(0, "down") and not links.impaired(1, "down")
    for k in range(5):
        assert links.pass_through(0.0, 0, "down", bytes([k]) * 100, "gcs") == []
    assert links.pass_through(0.0, 1, "down", b"x" * 100, "gcs") == [b"x" * 100]  # unlimited
    assert links.due(0.25) == [("down", 0, bytes([0]) * 100, "gcs"),
                               ("down", 0, bytes([1]) * 100, "gcs")]
    assert [d[2][0] for d in links.due(1.0)] == [2, 3, 4]


def test_a_shared_radio_carries_every_aircraft_both_ways_at_its_one_rate():
    links = Links([], 3, np.random.default_rng(0), shared=Channel(rate=1000.0, queue=1000.0))
    assert all(links.impaired(i, way) for i in range(3) for way in ("up", "down"))
    offered = 0
    for k in range(30):  # 3 kB offered in one instant to a 1 kB/s radio with a 1 kB buffer
        i, way = k % 3, ("up", "down")[k % 2]
        links.pass_through(0.0, i, way, b"y" * 100, None)
        offered += 100
    delivered = links.due(10.0)
    assert len(delivered) == 10 and links.overflowed == 20
    assert {d[1] for d in delivered} == {0, 1, 2}  # every aircraft had its turn
