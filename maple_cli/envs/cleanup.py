"""Cleanup: put the spam box in the bin and push the jello box to the table's far-left corner.

The paper's multi-stage task (reference notes section 8), rebuilt on robosuite 1.5's
ManipulationEnv template because the original lived in a robosuite 1.1 fork. Defining the
class registers it with robosuite, so `robosuite.make("Cleanup", ...)` works after import.

Geometry (world frame, table top at z 0.8, table centre at `table_offset`):
- storage bin at table-relative (-0.175, -0.175): floor half size (0.1, 0.15, 0.02) whose
  centre sits 0.02 above the table body's centre (floor top 1.5 cm above the table top, as
  the original's bin was a child of the table body), walls 1 cm thick and 10 cm tall
  standing on the table top (top edge at z 0.90);
- "spam", the pick-and-place box, half size (0.03, 0.0165, 0.02475), red;
- "jello", the push box, half size (0.042, 0.051, 0.015), green, wider than the Panda's
  8 cm opening so that it must be pushed;
- both spawn with x in [0.0, 0.16] and y in [-0.16, 0.16] around the table centre, with a
  uniformly random yaw, without overlapping.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections import OrderedDict

import numpy as np
from robosuite.models.objects import BoxObject, CompositeObject
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import add_to_dict

from maple_cli.control import quat_yaw
from maple_cli.envs.table_task import TableTopTask, table_arena

BIN_REL_XY = np.array([-0.175, -0.175])
BIN_FLOOR_HALF = np.array([0.1, 0.15, 0.02])
BIN_WALL_THICKNESS = 0.01
BIN_WALL_HEIGHT = 0.10
SPAM_HALF = (0.03, 0.0165, 0.02475)
JELLO_HALF = (0.042, 0.051, 0.015)
CORNER_REL_XY = np.array([-0.15, 0.15])
SPAWN_X = (0.0, 0.16)
SPAWN_Y = (-0.16, 0.16)
LIFT_Z = 0.925
"""Target height of the shaped lifting reward (clears the bin walls)."""
JELLO_SUCCESS_DIST = 0.10


def yaw_quat_wxyz(yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation by `yaw` about world z (MuJoCo's order)."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def look_at_camera(name: str, pos, target) -> ET.Element:
    """A fixed MuJoCo camera at `pos` looking at `target` (world), image up toward +z."""
    pos, target = np.asarray(pos, dtype=float), np.asarray(target, dtype=float)
    f = (target - pos) / np.linalg.norm(target - pos)
    x = np.cross(f, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(x, f)  # the camera looks along its -z, so y = (-f) x x = x x f
    axes = " ".join(f"{v:.5f}" for v in (*x, *y))
    return ET.Element(
        "camera", mode="fixed", name=name, pos=" ".join(f"{v:.4f}" for v in pos), xyaxes=axes
    )


class StorageBin(CompositeObject):
    """An open-top bin: a floor and four walls, fixed to the world (no joint)."""

    def __init__(self, name: str) -> None:
        fh, t, wh = BIN_FLOOR_HALF, BIN_WALL_THICKNESS, BIN_WALL_HEIGHT
        # Body origin at the floor's centre, placed 0.02 above the table body's centre (see
        # _load_model), so the table top is at local z = +0.005 and the floor top at 0.02.
        args: dict = {}
        add_to_dict(
            dic=args,
            geom_types="box",
            geom_locations=(0.0, 0.0, 0.0),
            geom_quats=(1, 0, 0, 0),
            geom_sizes=tuple(fh),
            geom_names="floor",
            geom_rgbas=(0.45, 0.3, 0.15, 1.0),
            geom_frictions=None,
        )
        # Walls stand on the table top (local z = +0.005).
        wall_z = 0.005 + wh / 2
        walls = [
            ((fh[0] + t / 2, 0.0), (t / 2, fh[1] + t, wh / 2)),
            ((-fh[0] - t / 2, 0.0), (t / 2, fh[1] + t, wh / 2)),
            ((0.0, fh[1] + t / 2), (fh[0], t / 2, wh / 2)),
            ((0.0, -fh[1] - t / 2), (fh[0], t / 2, wh / 2)),
        ]
        for i, ((x, y), size) in enumerate(walls):
            add_to_dict(
                dic=args,
                geom_types="box",
                geom_locations=(x, y, wall_z),
                geom_quats=(1, 0, 0, 0),
                geom_sizes=size,
                geom_names=f"wall{i}",
                geom_rgbas=(0.55, 0.4, 0.25, 1.0),
                geom_frictions=None,
            )
        half = (fh[0] + t, fh[1] + t, wh / 2 + 0.02)
        super().__init__(
            name=name,
            total_size=half,
            locations_relative_to_center=True,
            joints=None,
            obj_types="all",
            density=1000.0,
            **args,
        )


class Cleanup(TableTopTask):
    """Spam into the bin (pick and place) and jello into the far-left corner (push).

    Accepts Lift's keyword arguments plus `table_offset` (reference (-0.075, 0, 0.8)).
    Reward (shaped) = reward_scale * (pnp + push) / 2, each part in [0, 1]:
    pnp = 1 if the spam is in the bin, else the best of reaching 0.1 * (1 - tanh(10 d)),
    grasping 0.35, lifting 0.35 + 0.15 * (1 - tanh(15 * height deficit to z 0.925)) and
    hovering lift + 0.2 * (1 - tanh(10 * xy distance to the bin));
    push = 1 - tanh(5 * xy distance of the jello to the corner target).
    The halving keeps the maximum per-step reward at reward_scale (robosuite's convention,
    and what reward_norm assumes); the original summed the parts. Sparse: reward_scale on
    success, else 0.
    """

    # ----- model -----
    def _load_model(self) -> None:
        super()._load_model()
        arena = table_arena(self)
        # The push target's success disk, drawn on the table top (visual only, no contact).
        corner = np.array([*CORNER_REL_XY, self.table_full_size[2] / 2 + 0.0005])
        arena.table_body.append(
            ET.Element(
                "geom",
                name="corner_target_visual",
                type="cylinder",
                pos=" ".join(f"{v:.4f}" for v in corner),
                size=f"{JELLO_SUCCESS_DIST} 0.0005",
                rgba="0.1 0.7 0.2 0.25",
                contype="0",
                conaffinity="0",
                group="1",
            )
        )

        arena.worldbody.append(
            look_at_camera("cleanup_view", (0.55, 0.35, 1.45), (-0.12, -0.02, 0.80))
        )

        self.bin = StorageBin("bin")
        table_centre_z = self.table_offset[2] - self.table_full_size[2] / 2
        self.bin_pos = np.array(
            [*(self.table_offset[:2] + BIN_REL_XY), table_centre_z + 0.02], dtype=float
        )
        self.bin.get_obj().set("pos", " ".join(f"{v:.5f}" for v in self.bin_pos))
        self.spam = BoxObject(name="spam", size=SPAM_HALF, rgba=[0.85, 0.1, 0.1, 1], density=500.0)
        self.jello = BoxObject(
            name="jello",
            size=JELLO_HALF,
            rgba=[0.1, 0.7, 0.2, 1],
            density=500.0,
            friction=(0.6, 5e-3, 1e-4),
        )
        self.model = ManipulationTask(
            mujoco_arena=arena,
            mujoco_robots=[robot.robot_model for robot in self.robots],
            mujoco_objects=[self.bin, self.spam, self.jello],
        )

    def _setup_references(self) -> None:
        super()._setup_references()
        self.spam_body_id = self.sim.model.body_name2id(self.spam.root_body)
        self.jello_body_id = self.sim.model.body_name2id(self.jello.root_body)
        self.bin_body_id = self.sim.model.body_name2id(self.bin.root_body)

    def _setup_observables(self) -> OrderedDict:
        observables = super()._setup_observables()
        if not self.use_object_obs:
            return observables

        sensors = self._body_pose_sensors("spam", self.spam_body_id)
        sensors += self._body_pose_sensors("jello", self.jello_body_id)
        return self._add_observables(observables, sensors)

    def _reset_internal(self) -> None:
        super()._reset_internal()
        if self.deterministic_reset:
            return
        for obj, (pos, yaw) in zip((self.spam, self.jello), self._sample_placements(), strict=True):
            qpos = np.concatenate([pos, yaw_quat_wxyz(yaw)])
            self.sim.data.set_joint_qpos(obj.joints[0], qpos)

    def _sample_placements(self) -> list[tuple[np.ndarray, float]]:
        """Spam and jello poses from `self.rng` (read at reset time, so re-seeding works)."""
        radii = [np.linalg.norm(SPAM_HALF[:2]), np.linalg.norm(JELLO_HALF[:2])]
        heights = [SPAM_HALF[2], JELLO_HALF[2]]
        for _ in range(1000):
            xy = self.rng.uniform([SPAWN_X[0], SPAWN_Y[0]], [SPAWN_X[1], SPAWN_Y[1]], size=(2, 2))
            if np.linalg.norm(xy[0] - xy[1]) > radii[0] + radii[1]:
                break
        yaws = self.rng.uniform(0.0, 2 * np.pi, size=2)
        out = []
        for i in range(2):
            pos = np.array([*(self.table_offset[:2] + xy[i]), self.table_offset[2] + heights[i]])
            out.append((pos + np.array([0, 0, 0.001]), float(yaws[i])))
        return out

    # ----- task quantities -----
    @property
    def corner_target(self) -> np.ndarray:
        """The push target: table centre + (-0.15, +0.15), at table-top height."""
        return np.array([*(self.table_offset[:2] + CORNER_REL_XY), self.table_offset[2]])

    def maple_points(self) -> dict[str, np.ndarray]:
        """Named world positions for keypoints and plans (docs/contracts.md)."""
        d = self.sim.data
        return {
            "spam": np.array(d.body_xpos[self.spam_body_id]),
            "jello": np.array(d.body_xpos[self.jello_body_id]),
            "bin": self.bin_pos.copy(),
            "corner_target": self.corner_target,
        }

    def maple_yaws(self) -> dict[str, float]:
        """Object yaw about world z (rad), for grasp and push plans."""
        d = self.sim.data
        return {
            "spam": quat_yaw(d.body_xquat[self.spam_body_id]),
            "jello": quat_yaw(d.body_xquat[self.jello_body_id]),
            "bin": 0.0,
            "corner_target": 0.0,
        }

    def spam_in_bin(self) -> bool:
        """Spam within the bin's floor area and low (resting inside, not carried above)."""
        p = self.sim.data.body_xpos[self.spam_body_id]
        dx, dy = np.abs(p[:2] - self.bin_pos[:2])
        return bool(
            dx < BIN_FLOOR_HALF[0] and dy < BIN_FLOOR_HALF[1] and p[2] < self.table_offset[2] + 0.05
        )

    def jello_to_corner(self) -> float:
        """xy distance of the jello to the corner target (m)."""
        p = self.sim.data.body_xpos[self.jello_body_id]
        return float(np.linalg.norm(p[:2] - self.corner_target[:2]))

    def staged_rewards(self) -> tuple[float, float]:
        """(pnp, push) parts of the shaped reward, each in [0, 1]."""
        if self.spam_in_bin():
            pnp = 1.0
        else:
            gripper = self.robots[0].gripper
            dist = self._gripper_to_target(
                gripper, self.spam.root_body, "body", return_distance=True
            )
            r_reach = 0.1 * (1 - np.tanh(10.0 * dist))
            grasping = self._check_grasp(gripper, object_geoms=self.spam)
            r_grasp = 0.35 if grasping else 0.0
            p = self.sim.data.body_xpos[self.spam_body_id]
            r_lift = 0.0
            if grasping:
                r_lift = 0.35 + 0.15 * (1 - np.tanh(15.0 * max(LIFT_Z - p[2], 0.0)))
            d_xy = np.linalg.norm(p[:2] - self.bin_pos[:2])
            r_hover = r_lift + 0.2 * (1 - np.tanh(10.0 * d_xy))
            pnp = float(max(r_reach, r_grasp, r_lift, r_hover))
        push = float(1 - np.tanh(5.0 * self.jello_to_corner()))
        return pnp, push

    def reward(self, action=None) -> float:
        if self.reward_shaping:
            pnp, push = self.staged_rewards()
            r = (pnp + push) / 2
        else:
            r = 1.0 if self._check_success() else 0.0
        return r * self.reward_scale if self.reward_scale is not None else r

    def _check_success(self) -> bool:
        return self.spam_in_bin() and self.jello_to_corner() < JELLO_SUCCESS_DIST

    def visualize(self, vis_settings) -> None:
        super().visualize(vis_settings=vis_settings)
        if vis_settings["grippers"]:
            self._visualize_gripper_to_target(gripper=self.robots[0].gripper, target=self.spam)
