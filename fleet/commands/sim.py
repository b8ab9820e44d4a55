"""`fleet sim [MISSION]`: the paper's numerical experiments offline, without MAVLink.

Many random swarms at once under free or constant-speed unicycle dynamics; prints a summary
table and writes PNG plots and summary.json to an output directory.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `sim` subcommand to the CLI."""
    parser = subparsers.add_parser(
        "sim", help="simulate many swarms offline (the paper's experiments)", description=__doc__
    )
    parser.add_argument("mission", nargs="?", type=Path, help="mission TOML file")
    parser.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    """Run the simulation described by `args`; return the exit status."""
    from fleet.errors import FleetError

    raise FleetError("fleet sim is not implemented yet")
