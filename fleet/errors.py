"""Errors a user can cause. The CLI prints them on one line and exits non-zero."""


class FleetError(Exception):
    """A problem the user can fix: the message names the thing and what was expected."""

    exit_code = 2


class MissionError(FleetError):
    """A mission file that cannot be read or does not validate."""


class LinkError(FleetError):
    """A vehicle endpoint that cannot be opened or never answers."""

    exit_code = 3


class CommandRejected(FleetError):
    """A vehicle answered a command with DENIED, FAILED, UNSUPPORTED or never acknowledged it."""

    exit_code = 3
