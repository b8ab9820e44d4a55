"""The default mission under issue 11's full attack: 10^5 hostile datagrams at 3000 a second
from a second client (fakes.attack: junk, bad CRCs, cut-short packets, strangers, forged
heartbeats, positions, attitudes, speeds, clock jumps and ACKs for the five real system ids),
on one shared udpin: port, from the moment every vehicle is admitted.

The same mission is flown first without the attack, in the same run, as the baseline. The
fakes run at --speedup 2 (by default) so the attack, some 33 s of wall time, falls inside the
seeking. It prints, for both flights, whether the swarm converged, the time ratio (time to the
source over the straight-line bound) and the attacked ratio over the clean one; for the attack,
the datagrams sent by kind and the rate achieved, and whether the summary's counters account
for every one (forged under `foreign`, strangers under `strays`, no-MAVLink under
`bad_packets`), whether anyone else joined and whether a route moved.

    .venv/bin/python bench/hostile.py [--count 100000] [--rate 3000] [--speedup 2]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))


def flight(folder: Path, name: str, attack, speedup: float) -> dict:
    from test_pinning_e2e import fly_on_shared_port

    t0 = time.monotonic()
    run = fly_on_shared_port(folder, name, attack, speedup=speedup, timeout=900.0)
    wall = time.monotonic() - t0
    if run.folder is None or not (run.folder / "run.json").exists():
        raise SystemExit(f"bench/hostile.py: the {name} flight left no run.json: {run.stderr}")
    summary = run.manifest["summary"]
    bound, reached = summary.get("straight_line_bound"), summary.get("time_to_source")
    return {"converged": summary["converged"], "exit": run.returncode, "wall_s": round(wall, 1),
            "ratio": round(reached / bound, 3) if bound and reached else None,
            "joins": run.stderr.count(" joined ("), "route_moves": run.stderr.count(
                "now heard from"), "foreign": sum(summary["foreign"].values()),
            "strays": sum(summary["strays"].values()), "bad_packets": summary["bad_packets"],
            "bad_readings": summary["bad_readings"]}


def main(argv: list[str] | None = None) -> int:
    from fakes.attack import NOT_MAVLINK, Attack

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=100_000)
    ap.add_argument("--rate", type=float, default=3000.0)
    ap.add_argument("--speedup", type=float, default=2.0)
    ap.add_argument("--out", type=Path, default=None, help="also write the results as JSON")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="fleet-hostile-") as tmp:
        folder = Path(tmp)
        (folder / "clean").mkdir()
        (folder / "attacked").mkdir()
        clean = flight(folder / "clean", "clean", Attack(0, 0.0, limit=0), args.speedup)
        attack = Attack(0, 0.0, rate=args.rate, limit=args.count)
        t0 = time.monotonic()
        attacked = flight(folder / "attacked", "attacked", attack, args.speedup)
        sent = dict(sorted(attack.sent.items()))
    total = sum(sent.values())
    span = attacked["wall_s"]
    accounted = (attacked["foreign"] == attack.forged and attacked["strays"] == sent.get(
        "stranger", 0) and attacked["bad_packets"] >= sum(sent.get(k, 0) for k in NOT_MAVLINK))
    result = {"clean": clean, "attacked": attacked, "sent": sent, "sent_total": total,
              "accounted": accounted, "speedup": args.speedup, "rate_asked": args.rate,
              "started": time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(t0))}
    for name, f in (("clean", clean), ("attacked", attacked)):
        print(f"{name:9s} converged={f['converged']} ratio={f['ratio']} joins={f['joins']} "
              f"route moves={f['route_moves']} wall={f['wall_s']} s")
    if clean["ratio"] and attacked["ratio"]:
        print(f"attacked ratio / clean ratio: {attacked['ratio'] / clean['ratio']:.3f}")
    print(f"sent {total} datagrams ({', '.join(f'{k} {n}' for k, n in sent.items())}) during a "
          f"{span:.0f} s flight; foreign {attacked['foreign']} (forged {attack.forged}), strays "
          f"{attacked['strays']}, undecodable {attacked['bad_packets']}, bad readings "
          f"{attacked['bad_readings']}: {'all accounted for' if accounted else 'NOT accounted'}")
    if args.out is not None:
        args.out.write_text(json.dumps(result, indent=2) + "\n")
    ok = clean["converged"] and attacked["converged"] and attacked["joins"] == 5 and \
        attacked["route_moves"] == 0 and accounted and total == args.count
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
