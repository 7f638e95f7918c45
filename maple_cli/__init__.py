"""maple: behavior primitives + hierarchical SAC on robosuite."""

__version__ = "0.1.0"
