"""fleet: a ground station that flies a fixed-wing swarm to the source of a scalar field.

The Python API (`fleet.api`) is importable from here: `fleet.load_mission`, `Mission.replace`,
`fleet.simulate`, `fleet.fly`, `fleet.replay` (see the README's "Python API"; the package that
replays telemetry logs is `fleet.playback`). Each name is loaded on first use, so
`fleet --help` and `fleet sim` stay quick and never load what they do not need.
"""

from fleet import api

__version__ = "0.1.0"
__all__ = ["__version__", "api", *api.__all__]


def __getattr__(name: str):
    if name in api.WHERE:
        return getattr(api, name)
    raise AttributeError(f"module 'fleet' has no attribute {name!r}")
