"""`fleet keys`: MAVLink 2 signing keys.

`fleet keys new FILE` writes a new random 32-byte key (64 hex digits, readable by its owner
only). `fleet keys install --key-file FILE ENDPOINT...` gives it to the aircraft on the
endpoints, as MAVProxy's signing module does: SETUP_SIGNING (the key and a timestamp) to each
vehicle heard, over the still unsigned link (or one signed with --current-key-file, to
replace a key); then it listens with the key and says which vehicles now sign what they send,
the proof the key took. An aircraft takes a key only disarmed: ArduPilot refuses SETUP_SIGNING
while armed and says so in a STATUSTEXT ("ERROR: Won't setup signing when armed"), which is
quoted. The key itself is never printed: the station names a key by
`fleet.link.signing.key_id`.

Exit status: 0 when every vehicle heard signs with the key; 2 for a bad argument (a key file
that cannot be used: `fleet.link.signing.load_key`); 3 when no vehicle answers, or some refused
the key or did not take it (one line each on stderr).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `keys` subcommand (and its `new` and `install`) to the CLI."""
    parser = subparsers.add_parser("keys", help="make MAVLink 2 signing keys and give them "
                                   "to aircraft", description=__doc__)
    sub = parser.add_subparsers(dest="action", required=True, parser_class=type(parser))
    new = sub.add_parser("new", help="write a new random key file")
    new.add_argument("file", type=Path, help="where to write it (must not exist)")
    new.set_defaults(func=new_key)
    install = sub.add_parser("install", help="send a key to disarmed aircraft (SETUP_SIGNING)",
                             description="Send a key to the aircraft on the endpoints and check "
                             "they sign with it. An aircraft takes a key only disarmed (ArduPilot "
                             "refuses SETUP_SIGNING while armed); each one that refuses is named. "
                             "Exit 0 when all sign with it, 2 for a bad argument or key file, 3 "
                             "when none answers or some refused.")
    install.add_argument("--key-file", type=Path, required=True,
                         help="the key: a small regular file of 64 hex digits or base64")
    install.add_argument("--current-key-file", type=Path, default=None,
                         help="the key the aircraft have now, to replace it (an aircraft "
                         "with a key takes only packets signed with it)")
    install.add_argument("endpoints", nargs="+", help="connection strings of the aircraft "
                         "(udpout:HOST:PORT, udpin:ADDR:PORT, tcp:HOST:PORT)")
    install.add_argument("--vehicles", type=int, default=None,
                         help="how many to wait for (default: one per endpoint)")
    install.add_argument("--timeout", type=float, default=10.0,
                         help="wall seconds to wait for them, and again for their signed "
                         "packets (default 10)")
    install.set_defaults(func=install_key)


def new_key(args: argparse.Namespace) -> int:
    """Write 32 random bytes as hex to `args.file`, mode 0600; refuse to overwrite."""
    import os

    from fleet.errors import FleetError
    from fleet.link.signing import key_id

    key = os.urandom(32)
    try:
        fd = os.open(args.file, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise FleetError(f"{args.file}: exists; not overwriting a key") from None
    except OSError as exc:
        raise FleetError(f"{args.file}: cannot write: {exc.strerror}") from None
    with os.fdopen(fd, "w", encoding="ascii") as out:
        out.write(key.hex() + "\n")
    print(f"fleet keys: wrote key {key_id(key)} to {args.file}")
    return 0


def install_key(args: argparse.Namespace) -> int:
    """Send the key to every vehicle heard on the endpoints and check they now sign; 0 if all
    of them do, 3 if some refused or did not take it (each named on stderr, with why), LinkError
    (exit 3) if none is heard, KeyFileError (exit 2) for a key file that cannot be used."""
    import sys
    import time

    from fleet.errors import LinkError
    from fleet.link.link import Link
    from fleet.link.signing import LinkSigning, key_id, load_key, now_stamp, setup_signing

    key = load_key(args.key_file)
    current = None
    if args.current_key_file is not None:
        current = LinkSigning(load_key(args.current_key_file))
    expected = args.vehicles or len(args.endpoints)
    with Link(args.endpoints, origin=(0.0, 0.0), signing=current) as link:
        ids = link.wait_for_vehicles(expected, timeout=args.timeout)
        if not ids:
            hint = "" if current else (" (an aircraft that has a key hears only packets "
                                       "signed with it: pass --current-key-file)")
            raise LinkError(f"no vehicle heard on {', '.join(args.endpoints)} within "
                            f"{args.timeout:g} s{hint}")
        armed = {sysid for sysid in ids if link.states[sysid].armed}
        stamp = now_stamp()
        for sysid in ids:
            link.send(sysid, setup_signing(sysid, link.states[sysid].component, key, stamp))
        # From now on listen with the key: only a vehicle that took it signs its packets (its
        # streams appear in the key's table). Unsigned ones still pass, so that a vehicle that
        # refused is heard saying why.
        signing = LinkSigning(key)
        for i, ep in enumerate(link.endpoints):
            ep.sign(signing.signing_for(i))
        signed: set[int] = set()
        said: dict[int, str] = {}
        deadline = time.monotonic() + args.timeout
        while time.monotonic() < deadline and len(signed | set(said)) < len(ids):
            said.update(signing_refusals(link.poll(0.05), ids, said))
            signed = {sysid for _, sysid, _ in signing.streams if sysid in ids}
        signing.save()
    for sysid in ids:
        if sysid in signed:
            print(f"fleet keys: vehicle {sysid}: key {key_id(key)} signs with it")
        else:
            print(f"fleet keys: vehicle {sysid}: {refusal(sysid in armed, said.get(sysid))}",
                  file=sys.stderr)
    return 0 if signed >= set(ids) else 3


def signing_refusals(events, ids, said: dict[int, str]) -> dict[int, str]:
    """The first STATUSTEXT about signing of each vehicle in `ids` not yet in `said`, among
    `events` (fleet.records.Event): what ArduPilot says when it refuses SETUP_SIGNING."""
    from fleet.records import EventKind

    found: dict[int, str] = {}
    for ev in events:
        if (ev.kind is EventKind.STATUSTEXT and ev.vehicle in ids and ev.vehicle not in said
                and ev.vehicle not in found and "signing" in ev.text.lower()):
            found[ev.vehicle] = ev.text.split(": ", 1)[-1]
    return found


def refusal(armed: bool, text: str | None) -> str:
    """The line for a vehicle that did not take the key: armed (as its heartbeat said) or
    not, and its own STATUSTEXT about signing, if it sent one."""
    if armed or (text is not None and "armed" in text.lower()):
        why = ("refused the key: the aircraft must be disarmed to take one; disarm it on the "
               "ground and install again")
    elif text is not None:
        why = "refused the key"
    else:
        why = "did not take the key (no packets signed with it)"
    return why + (f" (it said: {text})" if text is not None else "")
