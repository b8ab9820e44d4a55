"""fleet: a ground station that flies a fixed-wing swarm to the source of a scalar field."""

__version__ = "0.1.0"
