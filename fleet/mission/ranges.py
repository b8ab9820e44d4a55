"""The range of every number in a mission file: what the station and the fakes can really fly.

Each entry is (low, high, what): the closed interval a value (or each number of a list) must lie
in, and what the number is, for the error message. A number outside names its key and the range.
"""

from __future__ import annotations

import math

SEED = (0, 2**32 - 1, "a seed")
METRES = (-1e5, 1e5, "metres from home")

RANGES: dict[tuple[str, str], tuple[float, float, str]] = {
    ("swarm", "count"): (1, 1000, "vehicles (fakes over several MAVLink networks)"),
    ("swarm", "radius"): (1e-3, 1e5, "metres"),
    ("swarm", "centre"): METRES,
    ("swarm", "positions"): METRES,
    ("swarm", "headings_deg"): (-720.0, 720.0, "degrees"),
    ("swarm", "seed"): SEED,
    ("control", "k_gamma"): (1e-4, 100.0, "a gain in 1/s"),
    ("control", "speed"): (1e-3, 200.0, "an airspeed in m/s"),
    ("control", "max_turn_rate"): (1e-4, math.inf, "a turn rate in rad/s"),
    ("control", "rate_hz"): (0.5, 100.0, "control ticks per second of vehicle time"),
    ("control", "degenerate_below"): (0.0, 1.0, "a degeneracy measure"),
    ("control", "feed_tau"): (0.0, 60.0, "seconds (0: two control ticks)"),
    ("control", "search_after"): (0.0, 1e5, "seconds (0: derived)"),
    ("control", "search_spacing"): (0.0, 1e5, "metres (0: derived)"),
    ("run", "duration"): (1e-3, 1e6, "seconds of vehicle time"),
    ("run", "epsilon"): (1e-6, 1e6, "metres"),
    ("run", "hold"): (0.0, 1e6, "seconds of vehicle time"),
    ("vehicles", "speedup"): (0.01, 1000.0, "a simulation speed-up"),
    ("vehicles", "base_port"): (1024, 65535, "a UDP port"),
    ("vehicles", "roll_limit_deg"): (1.0, 89.0, "a bank limit in degrees"),
    ("vehicles", "roll_tau"): (0.0, 10.0, "seconds"),
    ("vehicles", "wind"): (-50.0, 50.0, "m/s"),
    ("vehicles", "gust"): (0.0, 20.0, "m/s (a gust component's standard deviation)"),
    ("vehicles", "gust_tau"): (0.1, 600.0, "seconds"),
    ("vehicles", "wind_turn"): (-90.0, 90.0, "degrees a second"),
    ("vehicles", "altitude"): (10.0, 10000.0, "metres above home for the first layer"),
    ("vehicles", "altitude_step"): (0.0, 1000.0, "metres between layers"),
    ("vehicles", "radio"): (0.0, 1e9, "bytes per second (0: no radio limit)"),
    ("vehicles", "network_size"): (1, 254, "aircraft a MAVLink network (system ids 1..254)"),
    ("vehicles", "wait"): (0.1, 3600.0, "wall seconds"),
    ("sensor", "noise_std"): (0.0, 1e6, "field units"),
    ("sensor", "seed"): SEED,
    ("sim", "swarms"): (1, 10**6, "swarms"),
    ("sim", "robots"): (3, 1000, "robots a swarm"),
    ("sim", "dt"): (1e-5, 10.0, "seconds"),
    ("sim", "centroid_std"): (1e-6, 1e6, "metres"),
    ("sim", "radius"): (1e-6, 1e6, "metres"),
    ("sim", "epsilons"): (1e-9, 1e6, "metres"),
    ("sim", "k_gamma_compare"): (1e-4, 100.0, "gains in 1/s"),
    ("sim", "seed"): SEED,
    ("sim", "heading_noise_deg"): (0.0, 90.0, "degrees"),
    ("link", "budget"): (0.0, 1e7, "bytes per second per aircraft (0: no budget)"),
    ("sim", "rtol"): (1e-13, 1e-3, "a relative tolerance"),
    ("comms", "range"): (0.0, 1e6, "metres (0: not set)"),
    ("comms", "k"): (1, 1000, "neighbours"),
    ("comms", "rounds"): (1, 10000, "consensus rounds a control tick"),
    ("comms", "loss"): (0.0, 0.99, "a probability a message is lost"),
    ("comms", "step"): (0.0, 0.99, "a consensus step (0: Metropolis weights)"),
}

MAX_TOP_LAYER = 20000.0  # m above home: altitude + (count - 1) * altitude_step at the most
