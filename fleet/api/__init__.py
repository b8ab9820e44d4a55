"""fleet's Python API: what the `fleet` commands do, as functions for scripts and notebooks.

    import fleet

    mission = fleet.load_mission("missions/gaussian-5.toml")
    faster = mission.replace({"control.k_gamma": 1.0, "swarm.count": 7})
    study = fleet.simulate(faster, swarms=200, seed=1)    # the paper's experiment, offline
    print(study.table)
    run = fleet.fly(faster, out="runs")                   # against the fakes, as `fleet run`
    print(run.converged, run.summary.time_to_source, run.folder)
    again = fleet.api.replay(run.tlog)                    # rebuild and recompute its recording
    study = fleet.sweep("missions/sweep-gains.toml")      # cells on a local Dask cluster
    print(study.table, study.folder)

Units as everywhere in fleet: metres, seconds, radians inside (degrees in mission files).
"""

import importlib

# name -> the module that holds it; each loaded on first use, so a study never loads the link,
# Rerun or pymavlink (and `fleet sim` stays as light as it was)
WHERE = {"RunResult": "fleet.api.flights", "fly": "fleet.api.flights",
         "replay": "fleet.api.flights", "SimResult": "fleet.api.studies",
         "experiment_for": "fleet.api.studies", "simulate": "fleet.api.studies",
         "load_mission": "fleet.mission.check", "parse_mission": "fleet.mission.check",
         "Mission": "fleet.mission.spec", "ReplayResult": "fleet.playback.session",
         "load_sweep": "fleet.study.plan", "sweep": "fleet.study.runner",
         "SweepResult": "fleet.study.runner"}
__all__ = sorted(WHERE)


def __getattr__(name: str):
    if name in WHERE:
        return getattr(importlib.import_module(WHERE[name]), name)
    raise AttributeError(f"module 'fleet.api' has no attribute {name!r}")
