"""`fleet keys`: MAVLink 2 signing keys.

`fleet keys new FILE` writes a new random 32-byte key (64 hex digits, readable by its owner
only). `fleet keys install --key-file FILE ENDPOINT...` gives it to the aircraft on the
endpoints, as MAVProxy's signing module does: SETUP_SIGNING (the key and a timestamp) to each
vehicle heard, over the still unsigned link (or one signed with --current-key-file, to
replace a key); then it listens with the key and says which
vehicles now sign what they send, the proof the key took. The key itself is never printed:
the station names a key by `fleet.link.signing.key_id`.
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
    install = sub.add_parser("install", help="send a key to aircraft (SETUP_SIGNING)")
    install.add_argument("--key-file", type=Path, required=True,
                         help="the key (64 hex digits or base64)")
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
    of them do, 1 if some do not (named), LinkError (exit 3) if none is heard."""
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
        stamp = now_stamp()
        for sysid in ids:
            link.send(sysid, setup_signing(sysid, link.states[sysid].component, key, stamp))
        # From now on listen with the key: only a vehicle that took it signs its packets.
        signing = LinkSigning(key, require=True)
        for i, ep in enumerate(link.endpoints):
            ep.sign(signing.signing_for(i))
        signed: set[int] = set()
        deadline = time.monotonic() + args.timeout
        heartbeats = {sysid: link.states[sysid].packets for sysid in ids}
        while time.monotonic() < deadline and len(signed) < len(ids):
            link.poll(0.05)
            signed |= {i for i in ids if link.states[i].packets > heartbeats[i]}
        signing.save()
    for sysid in ids:
        state = "signs with it" if sysid in signed else "did not take it (no signed packets)"
        print(f"fleet keys: vehicle {sysid}: key {key_id(key)} {state}")
    return 0 if len(signed) == len(ids) else 1
