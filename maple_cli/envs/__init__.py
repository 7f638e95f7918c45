"""robosuite tasks, the controller layer, affordances and the PAMDP environment.

Importing this package registers maple's task classes with robosuite, including our own
tasks (Cleanup, PegInsertion), and keeps robosuite's console logger to warnings (it logs
every controller-config load at INFO, which drowns a run's own progress lines).
"""

from __future__ import annotations

import logging

from robosuite.utils.log_utils import ROBOSUITE_DEFAULT_LOGGER

from maple_cli.envs import cleanup, peg_insertion  # noqa: F401  (registers the tasks)
from maple_cli.envs.factory import build_env, make_robosuite_env
from maple_cli.envs.pamdp import PrimitiveEnv

ROBOSUITE_DEFAULT_LOGGER.setLevel(logging.WARNING)

__all__ = ["PrimitiveEnv", "build_env", "make_robosuite_env"]
