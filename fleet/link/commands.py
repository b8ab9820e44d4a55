"""Acknowledged commands: COMMAND_LONG / COMMAND_INT matched to COMMAND_ACK on (vehicle, command).

As MAVSDK does, a command waits about 0.5 s for its ACK and is sent 3 times in all (COMMAND_LONG
with the confirmation field counting the retries) before it fails. The time-out is vehicle time
turned into wall time at the clock's current rate, floored at `min_wall` so a fast simulation
(or a busy station) does not retry faster than a loopback round trip and a tick can take:
``wait = max(timeout / clock.rate, min_wall)``.

A COMMAND_ACK carries no parameters, so two commands with the same id to the same vehicle
(several SET_MESSAGE_INTERVAL, say) could not be told apart: they queue, and only the head of
each (vehicle, command) queue is in flight.

A command may name a fallback: when the vehicle answers UNSUPPORTED, the same handle goes on as
the fallback command (ArduPlane builds without the guided-slew commands take
MAV_CMD_DO_CHANGE_ALTITUDE instead of MAV_CMD_GUIDED_CHANGE_ALTITUDE).
"""

from __future__ import annotations

import time
import zlib
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from fleet.errors import CommandRejected
from fleet.records import EventKind

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
IN_PROGRESS = mavlink.MAV_RESULT_IN_PROGRESS
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED


def command_name(command: int) -> str:
    """MAV_CMD name without its prefix, e.g. 'DO_SET_MODE' (or the number)."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name.removeprefix("MAV_CMD_") if entry else str(command)


def command_number(name: str) -> int | None:
    """The MAV_CMD number of a command named with or without its prefix, any case
    ("do_set_mode", "MAV_CMD_DO_SET_MODE"), or None when this dialect has no such command."""
    return getattr(mavlink, "MAV_CMD_" + name.upper().removeprefix("MAV_CMD_"), None)


def result_name(result: int) -> str:
    """MAV_RESULT name without its prefix, e.g. 'UNSUPPORTED'."""
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name.removeprefix("MAV_RESULT_") if entry else str(result)


@dataclass(eq=False)
class CommandHandle:
    """A command in flight or done.

    Attributes:
        sysid: target vehicle.  command: MAV_CMD number.
        params: the seven parameters (COMMAND_LONG order; for COMMAND_INT, x and y are sent as
            int32 and the seventh is z).
        frame: MAV_FRAME for COMMAND_INT, None for COMMAND_LONG.
        report: whether the link reports the outcome as an Event when it succeeds.
        fallback: (command, params, frame) to send instead if the vehicle answers UNSUPPORTED.
        replaced: the name of the command it fell back from, if it did.
        attempts: how many times it has been sent.
        result: MAV_RESULT of the final ACK; None while pending or after a time-out.
        error: the CommandRejected it ended with, None if accepted or pending.
        done: True once resolved.
    """

    sysid: int
    command: int
    params: tuple[float, ...]
    frame: int | None = None
    report: bool = True
    fallback: tuple[int, tuple[float, ...], int | None] | None = None
    replaced: str | None = None
    attempts: int = 0
    result: int | None = None
    error: CommandRejected | None = None
    done: bool = False
    deadline: float = field(default=0.0, repr=False)
    extensions: int = field(default=0, repr=False)
    paced: bool = field(default=False, repr=False)  # waits for its vehicle's next send slot

    @property
    def ok(self) -> bool:
        """True once accepted."""
        return self.done and self.error is None

    @property
    def name(self) -> str:
        """The command's MAV_CMD name."""
        return command_name(self.command)

    def message(self, component: int, attempt: int):
        """The pymavlink message of send number `attempt` (0 first) to `component` of the
        vehicle: COMMAND_LONG with the confirmation counting the retries, or COMMAND_INT in
        `frame` (x, y int32, the seventh parameter z)."""
        p = self.params
        if self.frame is None:
            return mavlink.MAVLink_command_long_message(
                self.sysid, component, self.command, min(attempt, 255), *p)
        return mavlink.MAVLink_command_int_message(
            self.sysid, component, self.frame, self.command, 0, 0, p[0], p[1], p[2], p[3],
            int(p[4]), int(p[5]), p[6])

    @property
    def answer(self) -> str:
        """The message that resolves it."""
        return "COMMAND_ACK"

    def raise_for_result(self) -> None:
        """Raise the CommandRejected it ended with, if any."""
        if self.error is not None:
            raise self.error


@dataclass(eq=False)
class ParamHandle(CommandHandle):
    """A PARAM_SET in flight or done: resolved by the PARAM_VALUE the vehicle answers with,
    accepted if it reads the value set (as float32), refused (FAILED) if it reads another.
    With `read`, a PARAM_REQUEST_READ instead: accepted with whatever it reads (`value` and
    `param_type` are then the vehicle's). A vehicle without the parameter does not answer: the
    handle fails after its tries. Its `command` is a key of its own (negative: no MAV_CMD has
    it), one per parameter name.
    """

    param: str = ""
    value: float = 0.0
    param_type: int = mavlink.MAV_PARAM_TYPE_REAL32
    read: bool = False

    @staticmethod
    def key(param: str) -> int:
        """The tracker's queue key of a parameter (distinct from every MAV_CMD number)."""
        return -1 - (zlib.crc32(param.encode()) & 0x7FFFFFFF)

    @property
    def name(self) -> str:
        return f"PARAM_{'REQUEST_READ' if self.read else 'SET'} {self.param}"

    @property
    def answer(self) -> str:
        return "PARAM_VALUE"

    def message(self, component: int, attempt: int):
        if self.read:
            return mavlink.MAVLink_param_request_read_message(self.sysid, component,
                                                              self.param.encode(), -1)
        return mavlink.MAVLink_param_set_message(self.sysid, component, self.param.encode(),
                                                 self.value, self.param_type)

    def reads(self, value: float) -> bool:
        """Whether a PARAM_VALUE of `value` says the set took (float32 round trip; any value
        answers a read)."""
        if self.read:
            return True
        set_to = float(np.float32(self.value))
        return abs(float(np.float32(value)) - set_to) <= 1e-6 * max(1.0, abs(self.value))


class CommandTracker:
    """Pending commands per (vehicle, command) queue, resolved by ACKs and time-outs.

    Args:
        send: transmits one attempt of a handle (attempt 0 is the first try).
        wall_timeout: returns the current time-out in wall seconds.
        tries: sends in all before giving up.
        spacing: returns the wall seconds between two sends to one vehicle (0: none): a
            command and its answer take their share of the vehicle's link budget
            (fleet.link.budget), so a thousand admissions are paced rather than a burst. A
            command held back waits in its queue and goes out from `check_timeouts`.
    """

    def __init__(
        self,
        send: Callable[[CommandHandle, int], None],
        wall_timeout: Callable[[], float],
        tries: int = 3,
        spacing: Callable[[], float] = lambda: 0.0,
    ) -> None:
        self._send = send
        self._wall_timeout = wall_timeout
        self._spacing = spacing
        self._next_send: dict[int, float] = {}  # sysid -> monotonic time of its next slot
        self._tries = tries
        self._queues: dict[tuple[int, int], deque[CommandHandle]] = {}

    @property
    def pending(self) -> int:
        """Commands queued or in flight."""
        return sum(len(q) for q in self._queues.values())

    def submit(self, handle: CommandHandle) -> CommandHandle:
        """Queue a command; it is sent at once if nothing with its key is in flight."""
        queue = self._queues.setdefault((handle.sysid, handle.command), deque())
        queue.append(handle)
        if len(queue) == 1:
            self._transmit(handle)
        return handle

    def _transmit(self, handle: CommandHandle) -> None:
        now = time.monotonic()
        slot = self._next_send.get(handle.sysid, 0.0)
        if now < slot:  # the vehicle's share of the link is spoken for: wait for the slot
            handle.deadline, handle.paced = slot, True
            return
        handle.paced = False
        spacing = self._spacing()
        if spacing > 0:
            self._next_send[handle.sysid] = now + spacing
        handle.deadline = now + self._wall_timeout()
        self._send(handle, handle.attempts)
        handle.attempts += 1

    def _dequeue(self, handle: CommandHandle) -> None:
        """Take the head `handle` off its queue and send the next one of that queue."""
        queue = self._queues[(handle.sysid, handle.command)]
        queue.popleft()
        if queue:
            self._transmit(queue[0])
        else:
            del self._queues[(handle.sysid, handle.command)]

    def _finish(self, handle: CommandHandle, error: CommandRejected | None) -> None:
        handle.done = True
        handle.error = error
        self._dequeue(handle)

    def _fall_back(self, handle: CommandHandle) -> None:
        self._dequeue(handle)
        handle.replaced = handle.name
        handle.command, handle.params, handle.frame = handle.fallback
        handle.fallback, handle.attempts, handle.extensions = None, 0, 0
        self.submit(handle)

    def on_ack(self, sysid: int, command: int, result: int) -> CommandHandle | None:
        """Apply a COMMAND_ACK; return the handle it resolved, or the handle that fell back to
        its fallback command (then still pending, `replaced` naming the command it left)."""
        queue = self._queues.get((sysid, command))
        if not queue or queue[0].attempts == 0:
            return None
        handle = queue[0]
        if result == IN_PROGRESS:
            if handle.extensions < 20:
                handle.extensions += 1
                handle.deadline = time.monotonic() + self._wall_timeout()
            return None
        if result == UNSUPPORTED and handle.fallback is not None:
            self._fall_back(handle)
            return handle
        handle.result = result
        error = None
        if result != ACCEPTED:
            error = CommandRejected(
                f"vehicle {sysid}: {handle.name} rejected with {result_name(result)}"
            )
        self._finish(handle, error)
        return handle

    def on_param(self, sysid: int, param: str, value: float, param_type: int | None = None
                 ) -> CommandHandle | None:
        """Apply a PARAM_VALUE (of MAV_PARAM_TYPE `param_type`); return the ParamHandle it
        resolved, if any."""
        queue = self._queues.get((sysid, ParamHandle.key(param)))
        if not queue or queue[0].attempts == 0:
            return None
        handle = queue[0]
        if handle.read:
            handle.value = value
            handle.param_type = handle.param_type if param_type is None else param_type
        if handle.reads(value):
            handle.result = ACCEPTED
            self._finish(handle, None)
        else:
            handle.result = mavlink.MAV_RESULT_FAILED
            self._finish(handle, CommandRejected(
                f"vehicle {sysid}: {handle.name} to {handle.value:g} reads {value:g}"))
        return handle

    def cancel(self, sysid: int) -> None:
        """Forget every command to vehicle `sysid` (its link is lost: nothing can answer them);
        their handles end with a CommandRejected saying so, not reported as refused."""
        for key in [k for k in self._queues if k[0] == sysid]:
            for handle in self._queues.pop(key):
                handle.done = True
                handle.error = CommandRejected(f"vehicle {sysid}: {handle.name} cancelled: "
                                               "its link is lost")

    def check_timeouts(self) -> list[CommandHandle]:
        """Retry or fail commands whose ACK is overdue; return the ones that failed."""
        now = time.monotonic()
        failed = []
        for queue in list(self._queues.values()):
            handle = queue[0]
            if now < handle.deadline:
                continue
            if handle.paced or handle.attempts < self._tries:
                self._transmit(handle)
            else:
                self._finish(
                    handle,
                    CommandRejected(
                        f"vehicle {handle.sysid}: {handle.name} got no {handle.answer} "
                        f"after {handle.attempts} tries"
                    ),
                )
                failed.append(handle)
        return failed


def padded(params) -> tuple[float, ...]:
    """The seven parameters of a command (a sequence of up to seven numbers), missing ones 0."""
    return tuple(float(v) for v in params) + (0.0,) * (7 - len(params))


def outcome(handle: CommandHandle) -> tuple[EventKind, str, str] | None:
    """What to report of a handle the tracker handed back: (kind, level, text) of its event,
    or None when there is nothing to say (accepted, and not to be reported)."""
    if isinstance(handle, ParamHandle) and handle.read and handle.result is None:
        return None  # no such parameter: an answer in itself, for the caller to tell
    if not handle.done:  # the tracker hands back a pending handle only when it fell back
        return (EventKind.FALLBACK, "warn", f"vehicle {handle.sysid}: {handle.replaced} "
                f"rejected with UNSUPPORTED; sending {handle.name} instead")
    if handle.error is not None:
        return EventKind.REJECTED, "error", str(handle.error)
    if handle.report:
        return EventKind.ACCEPTED, "info", f"vehicle {handle.sysid}: {handle.name} accepted"
    return None
