"""The MAVLink networks a mission of SITL or real aircraft names ([[vehicles.networks]]).

Each network is a table of its endpoints, its id offset and a name; a vehicle with system id s
on a network with offset o is fleet id o + s everywhere past the wire (fleet.link.network). The
networks' fleet ids (o + 1 .. o + 254) must not overlap, and no endpoint may be named twice.
"""

from __future__ import annotations

import re
from typing import Any

from fleet.errors import LinkError
from fleet.link.endpoint import parse_endpoint
from fleet.link.network import MAX_SYSID
from fleet.mission.spec import NetworkSpec

KEYS = {"name", "id_offset", "endpoints"}
MAX_OFFSET = 65535 - MAX_SYSID  # fleet ids are drawn as 16-bit class ids
_NAME = re.compile(r"[A-Za-z0-9_-]{1,32}")


def read_networks(fail, key: str, value: Any) -> tuple[NetworkSpec, ...]:
    """The [[vehicles.networks]] tables as NetworkSpecs; `fail(key, message)` builds the error."""
    if not isinstance(value, list) or not value:
        raise fail(key, f"expected one or more tables of name, id_offset and endpoints, got "
                        f"{value!r}")
    out, seen = [], {}
    for k, table in enumerate(value):
        here = f"{key}[{k}]"
        if not isinstance(table, dict):
            raise fail(here, f"expected a table of name, id_offset and endpoints, got {table!r}")
        unknown = sorted(set(table) - KEYS)
        if unknown:
            raise fail(f"{here} {unknown[0]}", f"unknown key (expected one of: "
                                               f"{', '.join(sorted(KEYS))})")
        name = table.get("name", f"net{k + 1}")
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            raise fail(f"{here} name", f"expected letters, digits, - or _ (at most 32), got "
                                       f"{name!r}")
        offset = table.get("id_offset", 0)
        if isinstance(offset, bool) or not isinstance(offset, int) or not (
                0 <= offset <= MAX_OFFSET):
            raise fail(f"{here} id_offset", f"expected a whole number in [0, {MAX_OFFSET}], got "
                                            f"{offset!r}")
        specs = table.get("endpoints")
        if not isinstance(specs, list) or not specs or not all(isinstance(e, str)
                                                               for e in specs):
            raise fail(f"{here} endpoints", f"expected a list of connection strings, got "
                                            f"{specs!r}")
        for i, spec in enumerate(specs):
            try:
                parsed = parse_endpoint(spec)
            except LinkError as exc:
                raise fail(f"{here} endpoints[{i}]", str(exc)) from None
            if parsed in seen:
                raise fail(f"{here} endpoints[{i}]", f"{spec!r} is already an endpoint of "
                                                     f"network {seen[parsed]!r}")
            seen[parsed] = name
        out.append(NetworkSpec(name, offset, tuple(specs)))
    _disjoint(fail, key, out)
    return tuple(out)


def _disjoint(fail, key: str, networks: list[NetworkSpec]) -> None:
    """No two networks share a name or a fleet id."""
    ordered = sorted(networks, key=lambda n: n.id_offset)
    for a, b in zip(ordered, ordered[1:], strict=False):
        if b.id_offset < a.id_offset + MAX_SYSID + 1:
            raise fail(key, f"networks {a.name!r} (id_offset {a.id_offset}) and {b.name!r} "
                            f"(id_offset {b.id_offset}) would share fleet ids: offsets must be "
                            f"at least {MAX_SYSID + 1} apart")
    names = [n.name for n in networks]
    for name in names:
        if names.count(name) > 1:
            raise fail(key, f"network name {name!r} is given twice")
