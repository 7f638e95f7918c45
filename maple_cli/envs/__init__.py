"""robosuite tasks, the controller layer, affordances and the PAMDP environment.

Importing this package registers maple's task classes with robosuite, including the custom
tasks (Cleanup, PegInsertion) once their modules exist.
"""

from __future__ import annotations

import importlib
import importlib.util

from maple_cli.envs.factory import build_env, make_robosuite_env
from maple_cli.envs.pamdp import PrimitiveEnv

for _name in ("cleanup", "peg_insertion"):
    if importlib.util.find_spec(f"maple_cli.envs.{_name}") is not None:
        importlib.import_module(f"maple_cli.envs.{_name}")

__all__ = ["PrimitiveEnv", "build_env", "make_robosuite_env"]
