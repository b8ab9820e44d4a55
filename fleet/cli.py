"""The `fleet` command line: parses arguments and hands each subcommand to its module.

Each module in `fleet.commands` exposes `register(subparsers)`; its heavy imports happen inside
the handler, so `fleet sim` never loads Rerun or pymavlink and `fleet --help` is instant.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys

from fleet import __version__
from fleet.errors import FleetError

COMMANDS = ("run", "sim", "sweep", "view", "replay", "keys")


class _Parser(argparse.ArgumentParser):
    """argparse that exits with status 2 and a one-line message on bad arguments."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="fleet",
        description="Fly a swarm of fixed-wing aircraft to the source of a scalar field over "
        "MAVLink (fake vehicles, ArduPlane SITL or real aircraft).",
    )
    parser.add_argument("--version", action="version", version=f"fleet {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMANDS:
        importlib.import_module(f"fleet.commands.{name}").register(sub)
    return parser


def _stdout_closed() -> bool:
    """Whether nobody reads our stdout any more (a pipe whose reader closed: POLLERR)."""
    import select

    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
    except (AttributeError, OSError, ValueError):  # no poll() here, or no stdout file
        return True


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args) or 0)
    except FleetError as exc:
        print(f"fleet {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"fleet {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # whoever read our output went away (`fleet sim ... | head`): stop quietly, and keep
        # Python's exit from failing again on flushing the same closed pipe. Another pipe
        # (a socket, a child's) is a real error, and raised.
        if not _stdout_closed():
            raise
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, what a shell reports for a writer whose pipe closed


if __name__ == "__main__":
    sys.exit(main())
