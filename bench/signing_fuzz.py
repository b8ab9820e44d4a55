"""Issue 21's fuzz of the fakes' signing at full size: 10^5 hostile datagrams (fakes.attack.Fuzz:
SETUP_SIGNING with random keys, unsigned, signed with random keys and all-zero, its payload in
MAVLink 1 frames, junk, bad CRCs, cut-short packets) at three ARMED fakes on 127.0.0.1, first
without a key, then with one (--signing-key-file).

Before each fuzz and after it, every vehicle's station (a pymavlink client, signed with the key
when the fakes have one) reads a parameter ROUNDS times; the median round trip before is the
baseline of the one after, in the same run. It prints the datagrams sent by kind and the rate
achieved, the keys offered to each vehicle and the refusals heard, whether every vehicle still
answers (parameter read, a position stream, armed heartbeats signed as before), and what the
fakes counted (their log at exit).

    .venv/bin/python bench/signing_fuzz.py [--count 100000] [--rate 4000] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

VEHICLES = 3
ROUNDS = 20


def round_trips(client) -> list[float]:
    """Wall seconds of ROUNDS parameter reads answered (a lost one is retried, and timed from
    its own send), after reading what had queued up: a keyed fake streams to its station all
    through the fuzz, and nobody reads it then."""
    while client.conn.recv_match(blocking=False) is not None:
        pass
    out = []
    for _ in range(ROUNDS):
        for _ in range(3):
            t0 = time.monotonic()
            client.mav.param_request_read_send(client.target, 1, b"ROLL_LIMIT_DEG", -1)
            if client.recv("PARAM_VALUE", timeout=2.0) is not None:
                out.append(time.monotonic() - t0)
                break
    return out


def serves(client, signed: bool) -> bool:
    from test_signing_fuzz import still_serves

    try:
        still_serves(client, signed)
    except AssertionError:
        return False
    return True


def case(keyed: bool, count: int, rate: float, folder: Path) -> dict:
    from fakes_util import Client, fakes
    from test_signing_fuzz import KEY, signed_client

    from fakes.attack import Fuzz

    args = ["--log-level", "INFO"]
    if keyed:
        (folder / "fleet.key").write_text(KEY.hex() + "\n")
        args += ["--signing-key-file", str(folder / "fleet.key")]
    with fakes(*args, vehicles=VEHICLES, speedup=5.0) as (proc, base):
        make = signed_client if keyed else Client
        clients = [make(base + 10 * i, target=i + 1) for i in range(VEHICLES)]
        try:
            before_ok = all(serves(c, keyed) for c in clients)
            before = [t for c in clients for t in round_trips(c)]
            attack = Fuzz([base + 10 * i for i in range(VEHICLES)], count, rate)
            t0 = time.monotonic()
            attack.start()
            attack.join()
            wall = time.monotonic() - t0
            after_ok = all(serves(c, keyed) for c in clients)
            after = [t for c in clients for t in round_trips(c)]
        finally:
            for c in clients:
                c.close()
    log = [line for line in proc.stderr.read().splitlines() if line.startswith("fakes:")]
    sent = sum(attack.sent.values())
    return {
        "keyed": keyed, "sent": sent, "by_kind": attack.sent, "unsent": attack.unsent,
        "wall_s": round(wall, 2), "rate_per_s": round(sent / wall),
        "keys_offered": attack.offered, "refusals_heard": attack.refusals,
        "serves_before": before_ok, "serves_after": after_ok,
        "param_rtt_ms_before": round(1e3 * statistics.median(before), 2) if before else None,
        "param_rtt_ms_after": round(1e3 * statistics.median(after), 2) if after else None,
        "answered_after": f"{len(after)}/{ROUNDS * VEHICLES}",
        "fakes_log": log,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=100_000)
    ap.add_argument("--rate", type=float, default=4000.0)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        results = [case(keyed, args.count, args.rate, Path(tmp)) for keyed in (False, True)]
    for r in results:
        name = "keyed" if r["keyed"] else "unkeyed"
        print(f"{name}: sent {r['sent']} in {r['wall_s']} s ({r['rate_per_s']}/s), "
              f"{r['keys_offered']} keys offered, {r['refusals_heard']} refusals heard; "
              f"serves before {r['serves_before']}, after {r['serves_after']}; parameter "
              f"round trip {r['param_rtt_ms_before']} ms before, {r['param_rtt_ms_after']} ms "
              f"after ({r['answered_after']} answered)")
        for line in r["fakes_log"]:
            print(f"  {line}")
    if args.out:
        args.out.write_text(json.dumps(results, indent=2))
    return 0 if all(r["serves_after"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
