"""build_env: an ExperimentSpec -> a PrimitiveEnv over a configured robosuite task."""

from __future__ import annotations

import robosuite

from maple_cli.envs.controller import osc_config
from maple_cli.envs.pamdp import PrimitiveEnv
from maple_cli.envs.tasks import TASKS
from maple_cli.primitives.interpreter import check_primitive
from maple_cli.spec.primitive import PrimitiveSpec
from maple_cli.spec.schema import ExperimentSpec

ROBOSUITE_HORIZON = 10**7
"""robosuite's own horizon: never reached; the PAMDP counts the episode budget itself."""


def make_robosuite_env(spec: ExperimentSpec, render: bool = False):
    """The robosuite task of a spec, on the absolute-goal OSC controller at spec's rate."""
    task = spec.task
    kwargs = dict(
        robots=task.robot,
        controller_configs=osc_config(task.robot),
        has_renderer=False,
        has_offscreen_renderer=render,
        use_camera_obs=False,
        control_freq=task.control_freq,
        reward_scale=task.reward_scale,
        reward_shaping=task.reward_shaping,
        initialization_noise={"magnitude": task.initialization_noise, "type": "gaussian"},
        horizon=ROBOSUITE_HORIZON,
        ignore_done=True,
        hard_reset=False,
    )
    kwargs.update(task.kwargs)
    cls = TASKS.get(task.env)
    if cls is not None:
        return cls(**kwargs)
    env = robosuite.make(task.env, **kwargs)
    if not hasattr(env, "maple_points"):
        raise ValueError(
            f"task.env '{task.env}' has no maple_points(): use one of {', '.join(TASKS)}, "
            "Cleanup or PegInsertion"
        )
    return env


def build_env(
    spec: ExperimentSpec, render: bool = False, library: list[PrimitiveSpec] | None = None
) -> PrimitiveEnv:
    """The PAMDP environment of a spec (library loaded from primitives/ unless given)."""
    if library is None:
        from maple_cli.spec.loader import load_library

        library = load_library(spec)
    for prim in library:
        check_primitive(prim, spec.workspace)
    env = make_robosuite_env(spec, render=render)
    return PrimitiveEnv(spec, env, library)
