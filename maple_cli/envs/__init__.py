"""robosuite tasks, the controller layer, affordances and the PAMDP environment.

Importing this package registers maple's task classes with robosuite, including our own
tasks (Cleanup, PegInsertion), and keeps robosuite's console logger to warnings (it logs
every controller-config load at INFO, which drowns a run's own progress lines) without its
import-time notes about optional parts.
"""

from __future__ import annotations

import logging
import os

# Offscreen rendering (videos) without a display: EGL, which MuJoCo also runs on a CPU.
# robosuite picks its GL backend when first imported, so this comes before it; a user's own
# MUJOCO_GL wins.
os.environ.setdefault("MUJOCO_GL", "egl")

IMPORT_NOISE = (
    "No private macro file found",
    "It is recommended to use a private macro file",
    "To setup, run:",
    "Could not import robosuite_models",
    "Could not load the mink-based whole-body IK",
)
"""robosuite's import-time warnings about optional parts maple does not use (its own macro
file, extra robot models, the GR1 whole-body IK): filtered so that a one-line error stays one
line. Every other robosuite message passes."""
logging.getLogger("robosuite_logs").addFilter(
    lambda record: not str(record.msg).startswith(IMPORT_NOISE)
)

from robosuite.utils.log_utils import ROBOSUITE_DEFAULT_LOGGER  # noqa: E402

from maple_cli.envs import cleanup, peg_insertion  # noqa: E402, F401  (registers the tasks)
from maple_cli.envs.factory import build_env, make_robosuite_env  # noqa: E402
from maple_cli.envs.pamdp import PrimitiveEnv  # noqa: E402

ROBOSUITE_DEFAULT_LOGGER.setLevel(logging.WARNING)

__all__ = ["PrimitiveEnv", "build_env", "make_robosuite_env"]
