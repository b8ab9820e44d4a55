"""fleet: a ground station that flies a fixed-wing swarm to the source of a scalar field.

The Python API (`fleet.api`) is importable from here: `fleet.load_mission`, `Mission.replace`,
`fleet.simulate`, `fleet.fly` (see the README's "Python API"); its replay is
`fleet.api.replay`, `fleet.replay` being the replay package. Each name is loaded on first use,
so `fleet --help` and `fleet sim` stay quick and never load what they do not need.
"""

from fleet import api

__version__ = "0.1.0"
# Every name of the API but `replay`, which would hide the replay package.
__all__ = ["__version__", "api", *(name for name in api.__all__ if name != "replay")]


def __getattr__(name: str):
    if name != "replay" and name in api.WHERE:
        return getattr(api, name)
    raise AttributeError(f"module 'fleet' has no attribute {name!r}")
