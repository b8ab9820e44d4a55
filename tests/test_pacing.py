"""Which turn commands go out (fleet.link.pacing): every tick without a budget; under one, on a
bank change, within each aircraft's share of commands and refreshed inside ArduPlane's 3 s."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.link.pacing import REFRESH, TurnPacing

IDS = np.array([1, 2, 3])


def fly(pacing, values, ticks, period, marks=None):
    """Run `ticks` ticks of `period` s asking values(k) (N,); returns sends per vehicle and the
    times of the sends of each."""
    marks = np.zeros(len(IDS)) if marks is None else marks
    times = [[] for _ in IDS]
    for k in range(ticks):
        t = k * period
        v = values(k)
        due = pacing.due(IDS, v, marks, t)
        pacing.sent(IDS[due], v[due], marks[due], -v[due], t)
        for i in np.flatnonzero(due):
            times[i].append(t)
    return times


def test_without_a_budget_every_vehicle_is_sent_every_tick():
    times = fly(TurnPacing(), lambda k: np.full(3, 0.2), 50, 0.05)
    assert all(len(t) == 50 for t in times)


def test_a_held_bank_is_only_refreshed_well_inside_ardupilots_3_s_hold():
    times = fly(TurnPacing(math.radians(1.5), 0.156, 0.05), lambda k: np.full(3, 0.4), 200, 0.05)
    for t in times:
        gaps = np.diff(t)
        assert t[0] == 0.0 and np.all(gaps <= REFRESH + 0.05 + 1e-9) and np.all(gaps < 3.0)
        assert len(t) <= 10 / REFRESH + 1


@settings(deadline=None)  # a loaded machine is no failure
@given(st.floats(0.05, 1.0), st.sampled_from([0.02, 0.05, 0.1]))
def test_a_changing_bank_never_gets_more_than_its_share_of_commands(spacing, period):
    rng = np.random.default_rng(1)
    pacing = TurnPacing(math.radians(1.5), spacing, period)
    ticks = int(20.0 / period)
    times = fly(pacing, lambda k: rng.uniform(-0.7, 0.7, 3), ticks, period)
    span = (ticks - 1) * period
    for t in times:
        # the cell rate algorithm: at most one per spacing over the span, one tick early at most
        assert len(t) <= span / spacing + 2
        assert len(t) >= min(ticks, span / (spacing + period)) - 1  # and it is spent


def test_a_small_change_waits_for_the_refresh_a_large_one_goes_when_earned():
    pacing = TurnPacing(math.radians(1.5), 0.2, 0.05)
    base = np.zeros(3)
    pacing.sent(IDS, base, base, base, 0.0)
    small, large = np.full(3, math.radians(1.0)), np.full(3, math.radians(5.0))
    assert not pacing.due(IDS, small, base, 0.5).any()
    assert not pacing.due(IDS, large, base, 0.1).any()  # not earned yet
    assert pacing.due(IDS, large, base, 0.15).all()  # one tick early is allowed
    assert pacing.due(IDS, small, base, REFRESH).all()


def test_a_new_rejoining_mark_and_a_forgotten_vehicle_are_sent_at_once():
    pacing = TurnPacing(math.radians(1.5), 1.0, 0.0)
    zero = np.zeros(3)
    pacing.sent(IDS, zero, zero, np.full(3, 0.3), 0.0)
    assert list(pacing.due(IDS, zero, np.array([1.0, 0.0, 0.0]), 0.0)) == [True, False, False]
    pacing.forget([3])
    assert list(pacing.due(IDS, zero, zero, 0.0)) == [False, False, True]
    assert pacing.omega[3] == 0.3  # still flying what it was sent, until the next command
