"""PegInsertion: grasp a peg by its handle and insert it into a block's square hole.

The paper's contact-rich task (reference notes section 8), rebuilt on robosuite 1.5's
ManipulationEnv template. Defining the class registers it with robosuite, so
`robosuite.make("PegInsertion", ...)` works after import.

Geometry (world frame, table top at z 0.8, table centre at `table_offset`):
- the block sits on the table at table-relative (0, -0.30); its 6 x 6 cm square hole is
  16 cm long, centred 10 cm above the table top, and runs along world y (the original
  rotated the block -90 deg about z; here the walls are laid out along y directly). The
  peg goes in from the +y face (the robot side of the block is -x; the peg spawns at +y).
- the peg is one free body: a red shaft, half size (0.075, 0.02, 0.02), whose centre is the
  body origin, and a green handle, half size (0.025, 0.02, 0.02), at local x = -0.10. The
  peg axis v is the body's local +x (from the handle to the tip).
- spawn: x, y in [-0.08, 0.08] around the table centre, yaw within +-3pi/8 of -pi/2 (at
  -pi/2 the tip points at the hole).

Alignment (n = hole axis, the insertion direction world -y; c = hole centre; p = shaft
centre): t = (c - p).n, d = |n x (p - c)|, cos = n.v. Success: d < 0.05, |t| <= 0.05,
cos > 0.95 (the shaft at least 10.5 cm deep in the hole, nearly parallel to it).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
from robosuite.models.objects import CompositeObject
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import add_to_dict
from robosuite.utils.observables import sensor

from maple_cli.control import quat_yaw
from maple_cli.envs.cleanup import look_at_camera, yaw_quat_wxyz
from maple_cli.envs.table_task import TableTopTask, table_arena

HOLE_REL = np.array([0.0, -0.30, 0.10])
"""Hole centre relative to the table top centre."""
HOLE_HALF = 0.03
HOLE_HALF_LENGTH = 0.08
BLOCK_WALL = 0.025
HOLE_AXIS = np.array([0.0, -1.0, 0.0])
SHAFT_HALF = (0.075, 0.02, 0.02)
HANDLE_HALF = (0.025, 0.02, 0.02)
HANDLE_X = -0.10
SPAWN_XY = (-0.08, 0.08)
SPAWN_YAW = (-np.pi / 2 - 3 * np.pi / 8, -np.pi / 2 + 3 * np.pi / 8)
SUCCESS_D, SUCCESS_T, SUCCESS_COS = 0.05, 0.05, 0.95


class HoleBlock(CompositeObject):
    """A block with a square through-hole along y, fixed to the world (no joint).

    Body origin at the hole centre; a pedestal fills the space down to the table top."""

    def __init__(self, name: str, hole_height: float) -> None:
        h, L, w = HOLE_HALF, HOLE_HALF_LENGTH, BLOCK_WALL
        bottom = hole_height  # distance from the hole centre down to the table top
        args: dict = {}
        pieces = {
            # name: (centre, half size)
            "top": ((0.0, 0.0, h + w / 2), (h + w, L, w / 2)),
            "bottom": ((0.0, 0.0, -(h + bottom) / 2), (h + w, L, (bottom - h) / 2)),
            "left": ((-(h + w / 2), 0.0, 0.0), (w / 2, L, h)),
            "right": ((h + w / 2, 0.0, 0.0), (w / 2, L, h)),
        }
        for i, (pname, (pos, size)) in enumerate(pieces.items()):
            add_to_dict(
                dic=args,
                geom_types="box",
                geom_locations=pos,
                geom_quats=(1, 0, 0, 0),
                geom_sizes=size,
                geom_names=pname,
                geom_rgbas=(0.55, 0.42, 0.3, 1.0) if i % 2 == 0 else (0.5, 0.38, 0.27, 1.0),
                geom_frictions=(0.3, 5e-3, 1e-4),
            )
        super().__init__(
            name=name,
            total_size=(h + w, L, (bottom + h + w) / 2),
            locations_relative_to_center=True,
            joints=None,
            obj_types="all",
            density=1000.0,
            **args,
        )


class Peg(CompositeObject):
    """Shaft plus handle, one free body; origin at the shaft centre, axis along local x."""

    def __init__(self, name: str) -> None:
        args: dict = {}
        add_to_dict(
            dic=args,
            geom_types="box",
            geom_locations=(0.0, 0.0, 0.0),
            geom_quats=(1, 0, 0, 0),
            geom_sizes=SHAFT_HALF,
            geom_names="shaft",
            geom_rgbas=(0.85, 0.1, 0.1, 1.0),
            geom_frictions=(0.3, 5e-3, 1e-4),
        )
        add_to_dict(
            dic=args,
            geom_types="box",
            geom_locations=(HANDLE_X, 0.0, 0.0),
            geom_quats=(1, 0, 0, 0),
            geom_sizes=HANDLE_HALF,
            geom_names="handle",
            geom_rgbas=(0.1, 0.7, 0.2, 1.0),
            geom_frictions=(2.0, 0.05, 1e-3),
        )
        sites = [
            {"name": "handle_site", "pos": f"{HANDLE_X} 0 0", "size": "0.005", "rgba": "0 1 0 0"},
            {"name": "tip_site", "pos": f"{SHAFT_HALF[0]} 0 0", "size": "0.005", "rgba": "1 0 0 0"},
        ]
        super().__init__(
            name=name,
            total_size=(0.125, 0.02, 0.02),
            locations_relative_to_center=True,
            joints="default",
            sites=sites,
            obj_types="all",
            density=100.0,
            **args,
        )

    @property
    def handle_geoms(self) -> list[str]:
        return [self.correct_naming("handle")]


class PegInsertion(TableTopTask):
    """Grasp the peg's handle, align it with the hole, push it in.

    Accepts Lift's keyword arguments plus `table_offset` (reference (-0.075, 0, 0.8)).
    Reward (shaped) = reward_scale * the best of: reaching 0.1 * (1 - tanh(10 * eef to
    handle)); grasping the handle 0.15; aligning (while grasped) 0.15 + 0.70 * (cos_r + d_r
    + 5 t_r) / 7, cos_r = 1 - tanh(3 (1 - (cos + 1) / 2)), d_r = cos_r (1 - tanh(15 d)),
    t_r = cos_r d_r (1 - tanh(7.5 |t|)); 1 on success. Sparse: reward_scale on success.
    """

    # ----- model -----
    def _load_model(self) -> None:
        super()._load_model()
        arena = table_arena(self)

        self.hole_pos = self.table_offset + HOLE_REL
        arena.worldbody.append(
            look_at_camera("peg_view", (0.30, 0.50, 1.10), (-0.075, -0.18, 0.88))
        )
        self.block = HoleBlock("block", hole_height=HOLE_REL[2])
        # The block's body origin is the hole centre (its geoms are laid out around it).
        self.block.get_obj().set("pos", " ".join(f"{v:.5f}" for v in self.hole_pos))
        self.peg = Peg("peg")
        self.model = ManipulationTask(
            mujoco_arena=arena,
            mujoco_robots=[robot.robot_model for robot in self.robots],
            mujoco_objects=[self.block, self.peg],
        )

    def _setup_references(self) -> None:
        super()._setup_references()
        self.peg_body_id = self.sim.model.body_name2id(self.peg.root_body)
        self.handle_site_id = self.sim.model.site_name2id(self.peg.naming_prefix + "handle_site")
        self.tip_site_id = self.sim.model.site_name2id(self.peg.naming_prefix + "tip_site")

    def _setup_observables(self) -> OrderedDict:
        observables = super()._setup_observables()
        if not self.use_object_obs:
            return observables

        @sensor(modality="object")
        def peg_handle_pos(obs_cache):
            return np.array(self.sim.data.site_xpos[self.handle_site_id])

        @sensor(modality="object")
        def peg_to_hole(obs_cache):
            return self.hole_pos - self.sim.data.body_xpos[self.peg_body_id]

        @sensor(modality="object")
        def peg_alignment(obs_cache):
            t, d, cos = self.alignment()
            return np.array([t, d, cos])

        sensors = self._body_pose_sensors("peg", self.peg_body_id)
        sensors += [peg_handle_pos, peg_to_hole, peg_alignment]
        return self._add_observables(observables, sensors)

    def _reset_internal(self) -> None:
        super()._reset_internal()
        if self.deterministic_reset:
            return
        xy = self.rng.uniform(SPAWN_XY[0], SPAWN_XY[1], size=2)
        yaw = self.rng.uniform(*SPAWN_YAW)
        pos = np.array(
            [*(self.table_offset[:2] + xy), self.table_offset[2] + SHAFT_HALF[2] + 0.001]
        )
        self.sim.data.set_joint_qpos(self.peg.joints[0], np.concatenate([pos, yaw_quat_wxyz(yaw)]))

    # ----- task quantities -----
    def peg_axis(self) -> np.ndarray:
        """Unit vector along the peg from the handle to the tip (body local +x)."""
        return np.array(self.sim.data.body_xmat[self.peg_body_id]).reshape(3, 3)[:, 0]

    def alignment(self) -> tuple[float, float, float]:
        """(t, d, cos): depth offset along the hole axis, distance from it, axis cosine."""
        p = self.sim.data.body_xpos[self.peg_body_id]
        c = self.hole_pos
        t = float(np.dot(c - p, HOLE_AXIS))
        d = float(np.linalg.norm(np.cross(HOLE_AXIS, p - c)))
        cos = float(np.dot(HOLE_AXIS, self.peg_axis()))
        return t, d, cos

    def maple_points(self) -> dict[str, np.ndarray]:
        """Named world positions for keypoints and plans (docs/contracts.md).

        `hole` is the hole's CENTRE (half-way along its 16 cm); `hole_entrance` is the centre
        of its +y opening; `peg_handle` the handle centre (the grasp point); `peg` the shaft
        centre (the p of the alignment geometry); `peg_tip` the shaft's far end."""
        d = self.sim.data
        return {
            "peg_handle": np.array(d.site_xpos[self.handle_site_id]),
            "peg": np.array(d.body_xpos[self.peg_body_id]),
            "peg_tip": np.array(d.site_xpos[self.tip_site_id]),
            "hole": self.hole_pos.copy(),
            "hole_entrance": self.hole_pos - HOLE_AXIS * HOLE_HALF_LENGTH,
        }

    def maple_yaws(self) -> dict[str, float]:
        """Yaw about world z (rad): the peg's axis, and the hole axis (-pi/2 = world -y)."""
        y = quat_yaw(self.sim.data.body_xquat[self.peg_body_id])
        return {
            "peg_handle": y,
            "peg": y,
            "peg_tip": y,
            "hole": -np.pi / 2,
            "hole_entrance": -np.pi / 2,
        }

    def handle_grasped(self) -> bool:
        return self._check_grasp(self.robots[0].gripper, object_geoms=self.peg.handle_geoms)

    def staged_reward(self) -> float:
        """The shaped reward in [0, 1] before reward_scale."""
        if self._check_success():
            return 1.0
        dist = self._gripper_to_target(
            self.robots[0].gripper,
            self.peg.naming_prefix + "handle_site",
            "site",
            return_distance=True,
        )
        r_reach = 0.1 * (1 - np.tanh(10.0 * dist))
        if not self.handle_grasped():
            return float(r_reach)
        t, d, cos = self.alignment()
        cos_r = 1 - np.tanh(3.0 * (1 - (cos + 1) / 2))
        d_r = (1 - np.tanh(15.0 * d)) * cos_r
        t_r = (1 - np.tanh(7.5 * abs(t))) * cos_r * d_r
        r_align = 0.15 + 0.70 * (cos_r + d_r + 5 * t_r) / 7
        return float(max(r_reach, 0.15, r_align))

    def reward(self, action=None) -> float:
        r = self.staged_reward() if self.reward_shaping else float(self._check_success())
        return r * self.reward_scale if self.reward_scale is not None else r

    def _check_success(self) -> bool:
        t, d, cos = self.alignment()
        return bool(d < SUCCESS_D and abs(t) <= SUCCESS_T and cos > SUCCESS_COS)

    def visualize(self, vis_settings) -> None:
        super().visualize(vis_settings=vis_settings)
        if vis_settings["grippers"]:
            self._visualize_gripper_to_target(gripper=self.robots[0].gripper, target=self.peg)
