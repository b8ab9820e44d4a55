"""The fakes' command-line values for faults: each parser turns one flag's text into its fault,
or raises argparse.ArgumentTypeError naming the form it wants."""

from __future__ import annotations

import argparse
import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fakes import aircraft as A
from fakes.faults import (
    WILD_KINDS,
    Disarm,
    Fault,
    Landed,
    ModeSwitch,
    PowerOn,
    Reboot,
    Reject,
    Status,
    Text,
    Wild,
)
from fakes.impair import Impairment, LinkSpec

_NAMES = {name: number for number, name in A.MODE_NAMES.items()}


def fault(text: str) -> Fault:
    parts = text.split(":")
    try:
        sysid, silent = int(parts[0]), absolute(parts[1])
        back = math.inf if parts[2].lower() == "never" else absolute(parts[2])
    except (IndexError, ValueError):
        raise argparse.ArgumentTypeError(
            f"--fault wants SYSID:SILENT_AT:BACK_AT (BACK_AT may be 'never'), got {text!r}"
        ) from None
    return Fault(sysid, silent, back)


def reject(text: str) -> Reject:
    parts = text.split(":")
    try:
        sysid, name, count = int(parts[0]), parts[1], int(parts[2]) if len(parts) > 2 else 1
        command = int(name) if name.isdigit() else getattr(mavlink, "MAV_CMD_" + name.upper())
    except (IndexError, ValueError, AttributeError):
        raise argparse.ArgumentTypeError(
            f"--reject wants SYSID:COMMAND[:COUNT] (COMMAND a MAV_CMD number or name such as "
            f"DO_SET_MODE), got {text!r}"
        ) from None
    return Reject(sysid, command, count)


_WHEN = "+SECONDS: after the vehicle's first GUIDED"


def when(text: str) -> tuple[float, bool]:
    """A fault's time: (seconds >= 0, whether they count from the vehicle's first GUIDED, as a
    leading + says) or ValueError."""
    at = float(text)
    if not math.isfinite(at) or at < 0:
        raise ValueError(text)
    return at, text.strip().startswith("+")


def absolute(text: str) -> float:
    """A time of the fakes' own clock: seconds >= 0 with no + (which would count from a first
    GUIDED, as only `when` does), or ValueError."""
    at, after = when(text)
    if after:
        raise ValueError(text)
    return at


def switch(text: str) -> ModeSwitch:
    parts = text.split(":")
    try:
        sysid, (at, after), mode = int(parts[0]), when(parts[1]), _NAMES[parts[2].upper()]
        if len(parts) != 3:
            raise ValueError(text)
    except (IndexError, ValueError, KeyError):
        raise argparse.ArgumentTypeError(
            f"--mode-at wants SYSID:SIM_SECONDS:MODE ({_WHEN}; MODE one of "
            f"{', '.join(_NAMES)}), got {text!r}") from None
    return ModeSwitch(sysid, at, mode, after_guided=after)


def text(text: str) -> Text:
    parts = text.split(":", 3)
    try:
        sysid, (at, after), level, message = int(parts[0]), when(parts[1]), parts[2], parts[3]
        severity = int(level) if level.isdigit() else getattr(mavlink,
                                                               "MAV_SEVERITY_" + level.upper())
        if not 0 <= severity <= 7 or not message:
            raise ValueError
    except (IndexError, ValueError, AttributeError):
        raise argparse.ArgumentTypeError(
            f"--text wants SYSID:SIM_SECONDS:SEVERITY:TEXT ({_WHEN}; SEVERITY 0-7 or a name "
            f"such as CRITICAL), got {text!r}") from None
    return Text(sysid, at, severity, message, after_guided=after)


def reboot(text: str) -> Reboot:
    parts = text.split(":")
    try:
        sysid, at = int(parts[0]), absolute(parts[1])
        mode = _NAMES[parts[2].upper()] if len(parts) > 2 and parts[2] else None
        down = float(parts[3]) if len(parts) > 3 else 2.0
        if len(parts) > 4 or down < 0:
            raise ValueError
    except (IndexError, ValueError, KeyError):
        raise argparse.ArgumentTypeError(
            f"--reboot wants SYSID:SIM_SECONDS[:MODE[:DOWN]] (MODE one of {', '.join(_NAMES)}, "
            f"DOWN seconds >= 0), got {text!r}") from None
    return Reboot(sysid, at, mode, down)


def _at(flag: str, cls, after_guided: bool = True):
    """The argument type of a fault given as SYSID:SIM_SECONDS (`cls(sysid, at)`), the seconds
    after the vehicle's first GUIDED with a leading + where `after_guided`."""
    def parse(text: str):
        try:
            sysid, at = text.split(":")
            if not after_guided:
                return cls(int(sysid), absolute(at))
            at, after = when(at)
            return cls(int(sysid), at, after_guided=after)
        except ValueError:
            form = f"SIM_SECONDS ({_WHEN})" if after_guided else "SIM_SECONDS"
            raise argparse.ArgumentTypeError(f"{flag} wants SYSID:{form}, got {text!r}") from None
    return parse


power_on = _at("--power-on", PowerOn, after_guided=False)
disarm = _at("--disarm", Disarm)
landed = _at("--landed", Landed)


def status(text: str) -> Status:
    try:
        sysid, at, state = text.split(":")
        (at, after), state = when(at), (getattr(mavlink, f"MAV_STATE_{state.upper()}")
                                        if state.isalpha() else int(state))
        if not 0 <= state <= 8:
            raise ValueError
        return Status(int(sysid), at, state, after_guided=after)
    except (ValueError, AttributeError):
        raise argparse.ArgumentTypeError(
            f"--status wants SYSID:SIM_SECONDS:STATE ({_WHEN}; MAV_STATE 0-8 or a name such as "
            f"CRITICAL), got {text!r}") from None


def wild(text: str) -> Wild:
    try:
        sysid, start, end, kind = text.split(":")
        (start, after), (end, until_after) = when(start), when(end)
        w = Wild(int(sysid), start, end, kind, after_guided=after)
        if kind not in WILD_KINDS or not w.start < w.end or after != until_after:
            raise ValueError
        return w
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--wild wants SYSID:FROM:UNTIL:KIND (sim seconds FROM < UNTIL, both after the "
            f"vehicle's first GUIDED with a +, KIND one of {', '.join(WILD_KINDS)}), "
            f"got {text!r}") from None


def link(text: str) -> LinkSpec:
    parts = text.split(":")
    try:
        who, way, settings = parts
        sysid = 0 if who == "all" else int(who)
        if way not in ("down", "up", "both") or sysid < 0:
            raise ValueError
        values = {k: float(v) for k, v in (item.split("=") for item in settings.split(","))}
        imp = Impairment(**values)
        probabilities = (imp.loss, imp.duplicate, imp.reorder)
        if not all(0 <= p < 1 for p in probabilities) or min(
                imp.latency, imp.jitter, imp.rate, imp.queue) < 0:
            raise ValueError
    except (ValueError, TypeError):
        raise argparse.ArgumentTypeError(
            f"--link wants SYSID|all:down|up|both:KEY=VALUE,... with KEY one of loss, "
            f"duplicate, reorder (0 <= p < 1), latency, jitter (seconds >= 0), rate (bytes "
            f"per second), queue (bytes), got {text!r}"
        ) from None
    return LinkSpec(sysid, way, imp)


def radio(text: str) -> tuple[float, float]:
    """--radio RATE[,queue=BYTES]: the network's one shared radio channel."""
    head, _, tail = text.partition(",")
    try:
        rate = float(head)
        queue = float(tail.removeprefix("queue=")) if tail else 0.0
        if not rate > 0 or queue < 0 or (tail and not tail.startswith("queue=")):
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--radio wants BYTES_PER_S[,queue=BYTES] (positive), got {text!r}") from None
    return rate, queue


def add_fault_arguments(ap: argparse.ArgumentParser) -> None:
    """The fault flags of `python -m fakes`, each parsed by its function above."""
    ap.add_argument("--fault", type=fault, action="append", default=[],
                    help="SYSID:SILENT_AT:BACK_AT sim seconds (BACK_AT may be 'never')")
    ap.add_argument("--reject", type=reject, action="append", default=[],
                    help="SYSID:COMMAND[:COUNT]: answer FAILED to the first COUNT (default 1) "
                    "such commands, e.g. 3:DO_SET_MODE:2 (repeatable)")
    ap.add_argument("--mode-at", type=switch, action="append", default=[],
                    help="SYSID:SIM_SECONDS:MODE: the vehicle switches itself to MODE then, as "
                    "a pilot or a failsafe would (repeatable; +SECONDS counts from the vehicle's "
                    "first GUIDED here and in --text, --disarm, --status, --landed, --wild)")
    ap.add_argument("--text", type=text, action="append", default=[],
                    help="SYSID:SIM_SECONDS:SEVERITY:TEXT: the vehicle reports TEXT as a "
                    "STATUSTEXT then, as ArduPilot reports e.g. 2:40:CRITICAL:GPS Glitch "
                    "(repeatable)")
    ap.add_argument("--reboot", type=reboot, action="append", default=[],
                    help="SYSID:SIM_SECONDS[:MODE[:DOWN]]: the autopilot resets then: silent "
                    "DOWN s (default 2), then time_boot_ms from 0, only its heartbeat "
                    "streamed, in MODE (default: the mode it flew) (repeatable)")
    ap.add_argument("--power-on", type=power_on, action="append", default=[],
                    help="SYSID:SIM_SECONDS: nothing is heard of the vehicle before then; its "
                    "time_boot_ms starts then (repeatable)")
    ap.add_argument("--wild", type=wild, action="append", default=[],
                    help="SYSID:FROM:UNTIL:KIND: from FROM to UNTIL sim seconds (+FROM:+UNTIL: "
                    "after its first GUIDED) the vehicle also sends values no aircraft sends, "
                    "KIND one of clock, attitude, airspeed, position, jump, reading "
                    "(repeatable)")
    ap.add_argument("--disarm", type=disarm, action="append", default=[],
                    help="SYSID:SIM_SECONDS: the vehicle is disarmed by force then (a kill "
                    "switch): its motor stops and it is down (repeatable)")
    ap.add_argument("--landed", type=landed, action="append", default=[],
                    help="SYSID:SIM_SECONDS: from then its EXTENDED_SYS_STATE reports it on the "
                    "ground (its land detector's word), whatever it flies (repeatable)")
    ap.add_argument("--status", type=status, action="append", default=[],
                    help="SYSID:SIM_SECONDS:STATE: from then its heartbeat reports MAV_STATE "
                    "STATE, e.g. 3:40:CRITICAL as ArduPilot in a failsafe (repeatable)")
    ap.add_argument("--radio", type=radio, default=None, metavar="BYTES_PER_S[,queue=BYTES]",
                    help="one radio channel shared by every aircraft, both ways (a multipoint "
                    "network's; with several networks, each has its own): datagrams wait their "
                    "turn and a full buffer (default one second's worth) drops them")
    ap.add_argument("--link", type=link, action="append", default=[],
                    help="SYSID|all:down|up|both:KEY=VALUE,...: impair a radio link, KEY one of "
                    "loss, duplicate, reorder (probabilities) and latency, jitter (sim seconds), "
                    "e.g. all:both:loss=0.2,latency=0.1 (repeatable; later ones win)")
