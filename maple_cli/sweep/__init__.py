"""Sweeps: a grid of (spec x baseline x seed) `maple run` processes on a local pool or Ray."""

from maple_cli.sweep.backends import BackendError
from maple_cli.sweep.engine import Options, describe, plan, run
from maple_cli.sweep.grid import Grid, GridError, RunItem, discover_specs, expand, parse_seeds
from maple_cli.sweep.manifest import MANIFEST, Manifest

__all__ = [
    "BackendError",
    "MANIFEST",
    "Grid",
    "GridError",
    "Manifest",
    "Options",
    "RunItem",
    "describe",
    "discover_specs",
    "expand",
    "parse_seeds",
    "plan",
    "run",
]
