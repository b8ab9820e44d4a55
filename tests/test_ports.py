"""Parallel test workers choose UDP ports in ranges of their own (tests/conftest.py)."""

from __future__ import annotations

from conftest import PORTS, worker_ports

from fakes.ports import free_base_port


def test_each_worker_has_its_own_port_range_below_the_ephemeral_ports():
    for workers in (1, 2, 3, 8):
        ranges = [worker_ports(f"gw{i}", workers) for i in range(workers)]
        assert all(PORTS[0] <= low < high <= 32768 for low, high in ranges)
        assert all(a[1] <= b[0] for a, b in zip(ranges, ranges[1:], strict=False))
        assert all(high - low >= 1000 for low, high in ranges)  # room for 100 fakes
        assert all(low % 10 == 3 for low, _ in ranges)  # off the multiples of ten
    assert worker_ports("gw2", 2) == worker_ports("gw0", 2)  # a replaced worker's range


def test_free_ports_come_from_the_range_in_the_environment(monkeypatch):
    monkeypatch.setenv("FAKES_PORT_RANGE", "23003-23103")
    bases = {free_base_port(5) for _ in range(20)}
    assert all(b >= 23003 and b + 10 * 5 <= 23103 and b % 10 == 3 for b in bases)
    assert 25003 <= free_base_port(5, low=25003, high=25103) < 25053
