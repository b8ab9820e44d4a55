"""End to end: the default mission on a shared udpin: port under a stream of hostile datagrams
from another client on the machine (the short version of issue 11's 10^5 at 3000/s)."""

from __future__ import annotations

import pytest
from test_pinning_e2e import fly_on_shared_port

from fakes.attack import Attack

pytestmark = pytest.mark.e2e


@pytest.mark.slow
def test_the_mission_flies_through_hostile_traffic_and_accounts_for_it(tmp_path):
    """4000 hostile datagrams at 1000/s from the start of seeking on: all sent while the
    station flies (it seeks for some 8 s of wall time at the fakes' 10x)."""
    fuzzer = Attack(0, delay=0.0)
    run = fly_on_shared_port(tmp_path, "hostile", fuzzer)
    sent = fuzzer.sent
    assert run.returncode == 0, run.stdout + run.stderr
    summary = run.manifest["summary"]
    assert sum(sent.values()) == fuzzer.limit, sent
    assert summary["converged"] and summary["vehicles"] == [1, 2, 3, 4, 5], run.stdout
    assert run.stderr.count(" joined (") == 5, run.stderr  # nobody else ever joined
    assert "now heard from" not in run.stderr  # no route moved
    forged = fuzzer.forged
    # Every forged packet for a known vehicle came from a foreign address, a stranger's are
    # strays, what was no MAVLink is undecodable (a junk datagram may hold several bad runs).
    assert sum(summary["foreign"].values()) == forged, (summary["foreign"], sent)
    assert sum(summary["strays"].values()) == sent["stranger"], (summary["strays"], sent)
    assert summary["bad_packets"] >= sent["junk"] + sent["bad crc"] + sent["short"], sent
    assert summary["bad_readings"] == {}  # nothing forged even reached the sanity rules
