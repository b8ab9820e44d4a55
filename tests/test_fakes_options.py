"""The fakes' fault options: their times, as sim seconds since the start or, with a leading +,
seconds after the vehicle's first GUIDED; bad ones are refused in one line naming the form."""

from __future__ import annotations

import argparse

import pytest

from fakes import options


def test_a_plus_counts_from_the_first_guided_for_the_one_shot_faults():
    assert options.switch("2:+25:RTL").after_guided
    assert not options.switch("2:25:RTL").after_guided
    assert options.text("2:+4:CRITICAL:GPS Glitch").after_guided
    assert options.disarm("3:+40").at == pytest.approx(40.0)
    assert options.status("4:+40:CRITICAL").after_guided
    assert not options.landed("2:40").after_guided
    w = options.wild("1:+15:+35:clock")
    assert w.after_guided and (w.start, w.end) == (15.0, 35.0)


@pytest.mark.parametrize("parse, text, form", [
    (options.switch, "2:-1:RTL", "--mode-at wants SYSID:SIM_SECONDS:MODE (+SECONDS"),
    (options.switch, "2:+inf:RTL", "--mode-at wants"),
    (options.power_on, "2:+3", "--power-on wants SYSID:SIM_SECONDS, got '2:+3'"),
    (options.disarm, "3:nan", "--disarm wants SYSID:SIM_SECONDS (+SECONDS"),
    (options.status, "1:+x:CRITICAL", "--status wants SYSID:SIM_SECONDS:STATE"),
    (options.wild, "1:+15:35:clock", "--wild wants SYSID:FROM:UNTIL:KIND"),
    (options.fault, "2:+5:+10", "--fault wants SYSID:SILENT_AT:BACK_AT"),
    (options.reboot, "2:+30", "--reboot wants SYSID:SIM_SECONDS"),
])
def test_bad_fault_times_are_refused_naming_the_form(parse, text, form):
    with pytest.raises(argparse.ArgumentTypeError) as err:
        parse(text)
    assert form in str(err.value) and "\n" not in str(err.value)
