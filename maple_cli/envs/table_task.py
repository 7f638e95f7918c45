"""The base of our own table-top tasks: robosuite's table, its constructor and arena.

robosuite's built-in tasks each repeat a 30-argument constructor; our tasks take the same
keyword arguments (so `robosuite.make("Cleanup", ...)` accepts what Lift accepts) but
forward everything except the table and reward settings to ManipulationEnv unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.utils.observables import Observable, sensor
from robosuite.utils.transform_utils import convert_quat

from maple_cli.envs.lean_task import LeanTaskCode


class TableTopTask(LeanTaskCode, ManipulationEnv):
    """A ManipulationEnv on a table at `table_offset` (reference: (-0.075, 0, 0.8))."""

    def __init__(
        self,
        robots: Any,
        table_full_size: tuple[float, float, float] = (0.8, 0.8, 0.05),
        table_friction: tuple[float, float, float] = (1.0, 5e-3, 1e-4),
        table_offset: tuple[float, float, float] = (-0.075, 0.0, 0.8),
        use_object_obs: bool = True,
        reward_scale: float | None = 1.0,
        reward_shaping: bool = False,
        **kwargs: Any,
    ):
        self.table_full_size = table_full_size
        self.table_friction = table_friction
        self.table_offset = np.array(table_offset, dtype=float)
        self.reward_scale = reward_scale
        self.reward_shaping = reward_shaping
        self.use_object_obs = use_object_obs
        super().__init__(robots=robots, **kwargs)

    def _body_pose_sensors(self, name: str, body_id: int) -> list:
        """`<name>_pos` and `<name>_quat` (xyzw) sensors of one body, in world frame."""

        @sensor(modality="object")
        def pos(obs_cache):
            return np.array(self.sim.data.body_xpos[body_id])

        @sensor(modality="object")
        def quat(obs_cache):
            return convert_quat(np.array(self.sim.data.body_xquat[body_id]), to="xyzw")

        pos.__name__, quat.__name__ = f"{name}_pos", f"{name}_quat"
        return [pos, quat]

    def _add_observables(self, observables: dict, sensors: list) -> dict:
        """Register sensors (named by their function names) at the control rate."""
        for s in sensors:
            observables[s.__name__] = Observable(
                name=s.__name__, sensor=s, sampling_rate=self.control_freq
            )
        return observables


def table_arena(env: ManipulationEnv) -> TableArena:
    """Place env's robot at its table and build the TableArena from env's table settings
    (`table_full_size`, `table_friction`, `table_offset`)."""
    xpos = env.robots[0].robot_model.base_xpos_offset["table"](env.table_full_size[0])
    env.robots[0].robot_model.set_base_xpos(xpos)
    arena = TableArena(
        table_full_size=env.table_full_size,
        table_friction=env.table_friction,
        table_offset=env.table_offset,
    )
    arena.set_origin([0, 0, 0])
    return arena
