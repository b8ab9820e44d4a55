"""How the swarm holds up on real links: the default mission over lossy, slow links and through
drop-outs, many seeds a cell, flown on a Dask cluster (a local one by default).

Cells (every mission is missions/gaussian-5.toml with [swarm] seed = the run's seed):

- links: datagram loss {0, 10, 20, 40 %} x latency {0, 100, 300 ms}, both ways, every aircraft
  (the fakes' --link; latency in vehicle time);
- drop-outs on clean links: one aircraft silent 5, 15 or 30 s from a random time, one lost for
  good, one rebooted (its autopilot reset: streams gone, clock from 0), one powered on 40 s
  after the fakes started (the station starts with the other four).

For each cell it prints the fraction of missions that converged (the centroid held within
epsilon for the hold time), the median time ratio (time to the source over the straight-line
bound) and that median over the clean cell's, the false losses (loss events beyond the
scenario's own silences), the retries of admission steps, and the wall time. Every mission is a
`fleet run` subprocess (the station and its fakes), so the cells run in parallel as the cluster
allows. The clean cell is the baseline, flown in the same run.

    .venv/bin/python bench/resilience.py [--seeds 20] [--workers 2] [--scheduler ADDRESS]
        [--cells links drops] [--out bench-resilience.json]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

LOSSES = (0.0, 0.1, 0.2, 0.4)
LATENCIES = (0.0, 0.1, 0.3)
DROPS = ("silent 5 s", "silent 15 s", "silent 30 s", "lost for good", "rebooted",
         "joins 40 s late")


def link_cells() -> list[dict]:
    return [{"name": f"loss {loss:.0%}, latency {lat * 1000:.0f} ms", "loss": loss, "latency": lat}
            for loss in LOSSES for lat in LATENCIES]


def drop_cells() -> list[dict]:
    return [{"name": name, "drop": name} for name in DROPS]


def scenario(cell: dict, seed: int) -> tuple[dict, int]:
    """The [vehicles] keys of one mission of `cell` and the losses its own faults cause."""
    rng = random.Random(seed * 7919 + zlib.crc32(cell["name"].encode()))
    vehicle, at = rng.randint(1, 5), rng.uniform(20.0, 60.0)
    keys: dict = {}
    if cell.get("loss") or cell.get("latency"):
        keys["impairments"] = [{"loss": cell["loss"], "latency": cell["latency"]}]
    drop, expected = cell.get("drop"), 0
    if drop and drop.startswith("silent"):
        seconds = float(drop.split()[1])
        keys["faults"] = [{"vehicle": vehicle, "silent_at": at, "back_at": at + seconds}]
        expected = 1  # every silence here is over the 3 s loss time-out
    elif drop == "lost for good":
        keys["faults"] = [{"vehicle": vehicle, "silent_at": at}]
        expected = 1
    elif drop == "rebooted":
        keys["reboots"] = [{"vehicle": vehicle, "at": at}]
    elif drop == "joins 40 s late":
        keys["power_on"] = [{"vehicle": vehicle, "at": 40.0}]
        keys["wait"] = 2.0
    return keys, expected


def fly(cell: dict, seed: int) -> dict:
    """One mission of `cell` (a task on a Dask worker): its summary and counts."""
    from e2e_util import MISSIONS, _toml
    from fakes_util import free_base_port

    keys, expected = scenario(cell, seed)
    data = tomllib.loads((MISSIONS / "gaussian-5.toml").read_text())
    data["swarm"]["seed"] = seed
    data["vehicles"].update(keys)
    with tempfile.TemporaryDirectory(prefix="resilience-") as tmp:
        mission = Path(tmp) / "mission.toml"
        mission.write_text(_toml(data))
        started = time.monotonic()
        for _ in range(3):  # another worker may take the ports between the check and the bind
            proc = subprocess.run(
                [sys.executable, "-m", "fleet.cli", "run", str(mission), "--out",
                 str(Path(tmp) / "runs"), "--base-port", str(free_base_port(5))],
                capture_output=True, text=True, cwd=tmp, timeout=600,
                env=dict(os.environ, PYTHONPATH=str(ROOT)))
            if "cannot bind" not in proc.stderr:
                break
        folders = sorted((Path(tmp) / "runs").glob("*/run.json"))
        manifest = json.loads(folders[-1].read_text()) if folders else {}
    summary = manifest.get("summary") or {}
    tts, bound = summary.get("time_to_source"), summary.get("straight_line_bound")
    return {
        "cell": cell["name"], "seed": seed, "exit": proc.returncode,
        "converged": bool(summary.get("converged")),
        "ratio": tts / bound if tts and bound else None,
        "false_losses": max(0, sum(summary.get("lost", {}).values()) - expected),
        "retries": proc.stderr.count(": will retry "),
        "wall": time.monotonic() - started,
        "error": None if summary else proc.stderr.strip().splitlines()[-1:],
    }


def table(rows: list[dict], cells: list[dict]) -> str:
    clean = [r["ratio"] for r in rows if r["cell"] == link_cells()[0]["name"] and r["ratio"]]
    base = statistics.median(clean) if clean else None
    head = ("| cell | converged | median time ratio | vs clean | false losses | retries "
            "| missions |")
    lines = [head, "|" + "---|" * 7]
    for cell in cells:
        mine = [r for r in rows if r["cell"] == cell["name"]]
        ratios = [r["ratio"] for r in mine if r["ratio"]]
        med = statistics.median(ratios) if ratios else float("nan")
        rel = med / base if base and ratios else float("nan")
        lines.append(
            f"| {cell['name']} | {sum(r['converged'] for r in mine) / len(mine):.0%} | "
            f"{med:.2f} | {rel:.2f} | {sum(r['false_losses'] for r in mine)} | "
            f"{sum(r['retries'] for r in mine)} | {len(mine)} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="missions a cell")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 2,
                    help="local cluster workers (one mission each at a time)")
    ap.add_argument("--scheduler", help="address of a running Dask scheduler instead")
    ap.add_argument("--cells", nargs="+", choices=("links", "drops"), default=["links", "drops"])
    ap.add_argument("--out", type=Path, default=Path("bench-resilience.json"))
    args = ap.parse_args(argv)
    from distributed import Client, LocalCluster, as_completed

    cells = (link_cells() if "links" in args.cells else []) + (
        drop_cells() if "drops" in args.cells else [])
    if "links" not in args.cells:
        cells.insert(0, link_cells()[0])  # the clean baseline
    cluster = None if args.scheduler else LocalCluster(
        n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None)
    with Client(args.scheduler or cluster) as client:
        futures = [client.submit(fly, cell, seed, pure=False)
                   for seed in range(1, args.seeds + 1) for cell in cells]
        rows, started = [], time.monotonic()
        for done, future in enumerate(as_completed(futures), 1):
            rows.append(future.result())
            r = rows[-1]
            ratio = "" if r["ratio"] is None else f", ratio {r['ratio']:.2f}"
            print(f"[{done}/{len(futures)} {time.monotonic() - started:5.0f} s] {r['cell']}, "
                  f"seed {r['seed']}: {'converged' if r['converged'] else 'NOT converged'}"
                  f"{ratio}, false losses {r['false_losses']}, retries {r['retries']}",
                  flush=True)
    if cluster is not None:
        cluster.close()
    args.out.write_text(json.dumps(rows, indent=1) + "\n")
    print()
    print(table(rows, cells))
    print(f"\n{args.seeds} seeds a cell, {len(rows)} missions; rows in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
