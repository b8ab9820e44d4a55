"""`fleet sweep SWEEP.toml`: a parameter study on Dask `distributed`, many cells at once.

A base mission and axes over its keys (and named variants), each cell simulated (`sim`: many
random swarms, as `fleet sim`) or flown against the fakes (`live`, as `fleet run`, each cell on
its own ports). A local cluster with one worker per core by default; --scheduler for an existing
one. Writes cells/swarms tables (Parquet or CSV), table.txt, heatmap.png and summary.json;
finished cells are cached, so an interrupted sweep resumes where it stopped.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `sweep` subcommand to the CLI."""
    parser = subparsers.add_parser("sweep", help="run a parameter sweep on Dask (sim or live)",
                                   description=__doc__)
    parser.add_argument("sweep", type=Path, help="sweep TOML file (see fleet.study.plan)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="a running Dask scheduler, tcp://HOST:PORT (default: a local "
                        "cluster)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="local cluster workers (default: one per core; 0: no cluster, "
                        "the cells one after another in this process)")
    parser.add_argument("--out", type=Path, help="output folder (default runs/sweep-<name>)")
    parser.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    """Run the sweep and print its summary table; exit 1 when a cell crashed."""
    from fleet.errors import FleetError
    from fleet.study.plan import load_sweep
    from fleet.study.runner import sweep

    if args.workers is not None and args.workers < 0:
        raise FleetError(f"--workers must be 0 or more, got {args.workers}")
    if args.scheduler is not None and args.workers is not None:
        raise FleetError("--workers is for the local cluster; leave it out with --scheduler")
    result = sweep(load_sweep(args.sweep), args.out, scheduler=args.scheduler,
                   workers=args.workers)
    print(result.table)
    print(f"\n{len(result.results)} cells ({result.computed} computed, "
          f"{len(result.results) - result.computed} from the cache) in {result.folder}: "
          + ", ".join(p.name for p in result.files))
    crashed = [r for r in result.results.values() if r["status"] == "crashed"]
    return 1 if crashed else 0
