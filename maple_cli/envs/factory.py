"""build_env: an ExperimentSpec -> a PrimitiveEnv over a configured robosuite task."""

from __future__ import annotations

import importlib
import re

import robosuite

from maple_cli.envs.controller import match_gripper_speed, osc_config
from maple_cli.envs.pamdp import PrimitiveEnv
from maple_cli.envs.tasks import TASKS
from maple_cli.primitives.interpreter import BindError, check_primitive
from maple_cli.spec import SpecError
from maple_cli.spec.loader import primitive_path
from maple_cli.spec.primitive import PrimitiveSpec
from maple_cli.spec.schema import ExperimentSpec

ROBOSUITE_HORIZON = 10**7
"""robosuite's own horizon: never reached; the PAMDP counts the episode budget itself."""


def known_tasks() -> list[str]:
    """Every task.env name that works: maple's wrappers of robosuite's tasks, then any
    registered robosuite task with maple_points() (Cleanup, PegInsertion, a user's own)."""
    registered = getattr(robosuite.environments.base, "REGISTERED_ENVS", {})
    wrappers = set(TASKS.values())
    own = {n for n, c in registered.items() if hasattr(c, "maple_points") and c not in wrappers}
    return sorted(set(TASKS) | own)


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
    cls = task_class(spec)
    try:
        env = cls(**kwargs)
    except TypeError as e:
        m = re.search(r"unexpected keyword argument '(\w+)'", str(e))
        if m is None:
            raise
        if m.group(1) in task.kwargs:
            raise SpecError([f"task.kwargs: {task.env} does not take it ({e})"]) from None
        raise SpecError(
            [
                f"task.env: {task.env} does not take '{m.group(1)}', an argument maple gives "
                "every task; its constructor must accept robosuite's ManipulationEnv arguments"
            ]
        ) from None
    except KeyError as e:
        if e.args != (task.robot,):
            raise
        raise SpecError(
            [f"task.robot: robosuite has no robot '{task.robot}' (e.g. Panda)"]
        ) from None
    if task.gripper:
        for g in env.robots[0].gripper.values():
            match_gripper_speed(g)
    return env  # task_class made sure it has maple_points()


def task_class(spec: ExperimentSpec) -> type:
    """The environment class task.env names (after importing task.module); SpecError if none.

    Cheap (no simulation is built), so `maple validate` runs it too.
    """
    task = spec.task
    if task.module is not None:
        try:
            importlib.import_module(task.module)
        except ModuleNotFoundError as e:
            if e.name is None or not task.module.startswith(e.name):
                raise  # the module was found; something it imports is missing
            raise SpecError(
                [
                    f"task.module: cannot import '{task.module}' (no module '{e.name}'); "
                    "install it or put its folder on PYTHONPATH"
                ]
            ) from None
    if task.env in TASKS:
        return TASKS[task.env]
    registered = getattr(robosuite.environments.base, "REGISTERED_ENVS", {})
    known = ", ".join(known_tasks())
    if task.env not in registered:
        raise SpecError([f"task.env: unknown task '{task.env}' (known: {known})"])
    if not hasattr(registered[task.env], "maple_points"):
        raise SpecError([f"task.env: '{task.env}' has no maple_points(); use one of {known}"])
    return registered[task.env]


def check_keypoints(spec: ExperimentSpec, env) -> None:
    """Every keypoint object must be a point the task names (a typo would score 0 silently)."""
    names = set(getattr(env, "point_names", ()) or ()) | set(env.maple_points())
    errors = []
    for group_name, group in spec.affordances.groups.items():
        if group.keypoints == "none":
            continue
        for i, kp in enumerate(group.keypoints):
            if kp.object is not None and kp.object not in names:
                errors.append(
                    f"affordances.groups.{group_name}.keypoints.{i}.object: '{kp.object}' is "
                    f"not a point of {spec.task.env} (known: {', '.join(sorted(names))})"
                )
    if errors:
        raise SpecError(errors)


def build_env(
    spec: ExperimentSpec, render: bool = False, library: list[PrimitiveSpec] | None = None
) -> PrimitiveEnv:
    """The PAMDP environment of a spec (library loaded from primitives/ unless given)."""
    if library is None:
        from maple_cli.spec.loader import load_library

        library = load_library(spec)
    for prim in library:
        try:
            check_primitive(prim, spec.workspace)
        except BindError as e:
            try:
                where = str(primitive_path(prim.name, spec.library.dirs))
            except FileNotFoundError:
                where = f"library.names: {prim.name}"
            raise SpecError([f"{where}: {e}"]) from None
    env = make_robosuite_env(spec, render=render)
    try:
        check_keypoints(spec, env)
        return PrimitiveEnv(spec, env, library)  # its first reset checks task.observations
    except BaseException:
        env.close()
        raise
