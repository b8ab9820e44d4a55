"""Address pinning (fleet.link.pinning) on its own: which packets of a vehicle are believed."""

from __future__ import annotations

from types import SimpleNamespace

from fleet.link.pinning import Pins
from fleet.link.state import VehicleState
from fleet.records import EventKind

EP = SimpleNamespace(spec="udpin:127.0.0.1:14550")
HOME, OTHER = ("127.0.0.1", 40001), ("127.0.0.1", 40000)


def pinned(seen: float = 10.0) -> tuple[Pins, VehicleState]:
    pins, s = Pins(), VehicleState(3)
    assert pins.accepts(None, 3, EP, HOME, 0.0, [])  # not heard yet: anyone may be first
    pins.pin(3, EP, HOME)
    s.seen = seen
    return pins, s


def test_packets_from_another_address_are_dropped_counted_and_named_once():
    pins, s = pinned()
    events = []
    assert not any([pins.accepts(s, 3, EP, OTHER, 10.5, events) for _ in range(5)])
    assert pins.foreign == {3: 5} and pins.routes[3].address == HOME
    [e] = events
    assert e.kind is EventKind.FOREIGN and e.vehicle == 3
    assert e.text.startswith("packets for vehicle 3 from 127.0.0.1:40000 on udpin:")
    assert pins.accepts(s, 3, EP, HOME, 10.6, events)


def test_the_route_moves_only_after_the_pinned_address_was_silent_for_the_loss_timeout():
    pins, s = pinned(seen=10.0)
    events = []
    assert not pins.accepts(s, 3, EP, OTHER, 12.9, events)
    assert pins.accepts(s, 3, EP, OTHER, 13.0, events)
    assert pins.routes[3].address == OTHER and "now heard from 127.0.0.1:40000" in events[-1].text
    s.seen = 13.0  # the link notes the packet it believed
    assert not pins.accepts(s, 3, EP, HOME, 13.1, [])  # and now the old one is the stranger


def test_other_vehicles_are_not_affected():
    pins, _ = pinned()
    assert pins.accepts(None, 4, EP, OTHER, 11.0, [])
