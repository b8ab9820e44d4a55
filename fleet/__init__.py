"""fleet: a ground station that flies a fixed-wing swarm to the source of a scalar field.

The Python API (`fleet.api`) is importable from here: `fleet.load_mission`, `Mission.replace`,
`fleet.simulate`, `fleet.fly` (see the README's "Python API"); its replay is
`fleet.api.replay`, `fleet.replay` being the replay package. It is loaded on first use, so
`fleet --help` and `fleet sim` stay quick and never load what they do not need.
"""

import importlib

__version__ = "0.1.0"
API = ("Mission", "ReplayResult", "RunResult", "SimResult", "experiment_for", "fly",
       "load_mission", "parse_mission", "simulate")
__all__ = ["__version__", *API]


def __getattr__(name: str):
    if name == "api":
        return importlib.import_module("fleet.api")
    if name in API:
        # By name, not by an import statement: the API imports every layer, and every layer
        # may import `fleet` for its shared modules; loading the API lazily keeps that no cycle.
        return getattr(importlib.import_module("fleet.api"), name)
    raise AttributeError(f"module 'fleet' has no attribute {name!r}")
