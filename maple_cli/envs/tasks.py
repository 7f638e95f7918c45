"""The six robosuite tasks of the paper's table, and PickPlaceBread (its transfer target),
configured as the reference, with maple's task interface.

Each class subclasses the robosuite 1.5 task and adds `maple_points()` (named world positions
for keypoints and plans) and `maple_yaws()` (object yaw about world z). Where robosuite 1.5
has no constructor argument for a reference setting, the subclass sets it:
- Lift: table offset (-0.075, 0, 0.8) (robosuite hard-codes (0, 0, 0.8)); cube half-size
  exactly 0.02 (robosuite draws 0.020..0.022); spawn +-0.03 (as robosuite).
- Stack: table offset (-0.075, 0, 0.8); cubes 0.02 / 0.025 and spawn +-0.08 (as robosuite);
  the original code's release bonus only as a labelled option (`task.kwargs.release_bonus`).
- NutAssemblyRound: pegs moved from robosuite's x = 0.23 to the reference's x = 0.05
  (y = +-0.1), inside the table-top workspace bounds, and 5 cm lower (body z 0.80, top at
  0.90 instead of 0.95) so that a nut held at the reach bounds' top (z 0.95) clears them.
- Wipe: 150 markers (robosuite: 100), table top at z 0.8 centred at x = 0.05 (robosuite:
  z 0.9 at x = 0.15) so that the reference's Wipe bounds cover the marked area, and no early
  termination (the PAMDP keeps its own budget and never ends an episode on success).
- PickPlaceCan, PickPlaceBread: both bins moved from robosuite's x = 0.1 to x = 0.0 (bin1
  (0, -0.25, 0.8), bin2 (0, 0.28, 0.8)), centred on the reference's bounds x in
  [-0.15, 0.15], so that the object's spawn area and its target quadrant lie inside them.
- Door: robosuite's layout, but the latch handle's bar stands 4 cm further out from the door
  panel (14 cm instead of 10): with the gripper pointing down, as the reference's
  position-only controller holds it, the Panda hand (about 20 cm wide across its fingers)
  cannot centre over robosuite's bar without hitting the panel, so no top grasp exists.
Subclassing a robosuite environment registers it under the class name, so robosuite.make
can build it.
"""

from __future__ import annotations

import numpy as np
from robosuite.environments.manipulation.door import Door
from robosuite.environments.manipulation.lift import Lift
from robosuite.environments.manipulation.nut_assembly import NutAssemblyRound
from robosuite.environments.manipulation.pick_place import PickPlaceBread, PickPlaceCan
from robosuite.environments.manipulation.stack import Stack
from robosuite.environments.manipulation.wipe import DEFAULT_WIPE_CONFIG, Wipe
from robosuite.models.objects import BoxObject
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import CustomMaterial
from robosuite.utils.placement_samplers import UniformRandomSampler

from maple_cli.control import quat_yaw
from maple_cli.envs.lean_task import LeanTaskCode
from maple_cli.envs.table_task import table_arena
from maple_cli.spec import SpecError

TABLE_OFFSET = (-0.075, 0.0, 0.8)
"""Reference table offset of the table-top tasks (the original fork's `table_offset`)."""


class MapleTask(LeanTaskCode):
    """Mixin: the interface maple needs from a task (points, yaws, the names it exposes),
    and the lean loop's exact task code (maple_cli.envs.lean_task)."""

    point_names: tuple[str, ...] = ()
    yaw_names: tuple[str, ...] = ()

    def maple_points(self) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def maple_yaws(self) -> dict[str, float]:
        return {}

    def _body_pos(self, body_id: int) -> np.ndarray:
        return np.array(self.sim.data.body_xpos[body_id])

    def _body_yaw(self, body_id: int) -> float:
        return quat_yaw(self.sim.data.body_xquat[body_id])


def _red_wood() -> CustomMaterial:
    return CustomMaterial(
        texture="WoodRed",
        tex_name="redwood",
        mat_name="redwood_mat",
        tex_attrib={"type": "cube"},
        mat_attrib={"texrepeat": "1 1", "specular": "0.4", "shininess": "0.1"},
    )


class MapleLift(MapleTask, Lift):
    """Lift with the reference table offset and a 0.02 m (half-size) cube."""

    point_names = ("cube", "table_center")
    yaw_names = ("cube",)

    def _load_model(self) -> None:
        self.table_offset = np.array(TABLE_OFFSET)
        super(Lift, self)._load_model()
        arena = table_arena(self)
        self.cube = BoxObject(
            name="cube",
            size_min=[0.020, 0.020, 0.020],
            size_max=[0.020, 0.020, 0.020],
            rgba=[1, 0, 0, 1],
            material=_red_wood(),
            rng=self.rng,
        )
        self.placement_initializer = UniformRandomSampler(
            name="ObjectSampler",
            mujoco_objects=self.cube,
            x_range=[-0.03, 0.03],
            y_range=[-0.03, 0.03],
            rotation=None,
            ensure_object_boundary_in_range=False,
            ensure_valid_placement=True,
            reference_pos=self.table_offset,
            z_offset=0.01,
            rng=self.rng,
        )
        self.model = ManipulationTask(
            mujoco_arena=arena,
            mujoco_robots=[robot.robot_model for robot in self.robots],
            mujoco_objects=self.cube,
        )

    def maple_points(self) -> dict[str, np.ndarray]:
        return {"cube": self._body_pos(self.cube_body_id), "table_center": self.table_offset.copy()}

    def maple_yaws(self) -> dict[str, float]:
        return {"cube": self._body_yaw(self.cube_body_id)}


class MapleStack(MapleTask, Stack):
    """Stack with the reference table offset (robosuite's cubes and spawn range).

    `release_bonus` (a `task.kwargs` entry, default 0: robosuite's reward as is) adds to the
    stacking stage (2.0 before the reward_scale / 2 scaling) when cubeA rests on cubeB
    released: the original code's 2.0 makes a released stack pay 4.0 against the hover's
    1.5 (here 2.0 against 1.5). Beyond this project's tasks, for a labelled run only: with
    it a step pays up to reward_scale x (2 + bonus) / 2, so the 0-100 episode score is no
    longer bounded by 100 (docs/fidelity.md)."""

    point_names = ("cubeA", "cubeB")
    yaw_names = ("cubeA", "cubeB")

    def __init__(self, *args, release_bonus: float = 0.0, **kwargs) -> None:
        if (
            isinstance(release_bonus, bool)
            or not isinstance(release_bonus, int | float)
            or not 0.0 <= release_bonus <= 100.0
        ):
            raise SpecError(
                [
                    f"task.kwargs.release_bonus: {release_bonus!r} is not a number in "
                    "[0, 100]; the original code's is 2.0, 0 (the default) keeps robosuite's"
                ]
            )
        self.release_bonus = float(release_bonus)
        super().__init__(*args, **kwargs)

    def staged_rewards(self) -> tuple[float, float, float]:
        r_reach, r_lift, r_stack = super().staged_rewards()
        if r_stack > 0:  # stacked, released: robosuite's success test too (r_stack > 0)
            r_stack += self.release_bonus
        return r_reach, r_lift, r_stack

    def _load_model(self) -> None:
        self.table_offset = np.array(TABLE_OFFSET)
        super()._load_model()

    def maple_points(self) -> dict[str, np.ndarray]:
        return {
            "cubeA": self._body_pos(self.cubeA_body_id),
            "cubeB": self._body_pos(self.cubeB_body_id),
        }

    def maple_yaws(self) -> dict[str, float]:
        return {
            "cubeA": self._body_yaw(self.cubeA_body_id),
            "cubeB": self._body_yaw(self.cubeB_body_id),
        }


class MapleDoor(MapleTask, Door):
    """Door with latch (robosuite's layout); success when the hinge opens past 0.3 rad."""

    point_names = ("handle", "door")
    handle_standoff = 0.14
    """Distance of the handle bar from the latch axis along the door normal (robosuite 0.10)."""

    def _load_model(self) -> None:
        super()._load_model()
        body = self.model.worldbody
        d = self.handle_standoff
        body.find(".//geom[@name='Door_handle']").set("pos", f"0.075 {-d} 0")
        body.find(".//site[@name='Door_handle']").set("pos", f"0.125 {-d} 0")
        body.find(".//geom[@name='Door_handle_base']").set("fromto", f"0 0.0625 0 0 {-d - 0.025} 0")

    def maple_points(self) -> dict[str, np.ndarray]:
        return {
            "handle": np.array(self.sim.data.site_xpos[self.door_handle_site_id]),
            "door": self._body_pos(self.object_body_ids["door"]),
        }

    def maple_yaws(self) -> dict[str, float]:
        return {"hinge": float(self.sim.data.qpos[self.hinge_qpos_addr])}


class _MaplePickPlaceOne(MapleTask):
    """A one-object PickPlace (robosuite's bins, moved as the module docstring says).
    `bin2` is the centre of the target bin, `<object>_target` the centre of the quadrant
    robosuite's success test wants the object in."""

    obj = "Can"
    """robosuite's object name (Can, Bread)."""

    def __init__(self, **kwargs) -> None:
        kwargs.setdefault("bin1_pos", (0.0, -0.25, 0.8))
        kwargs.setdefault("bin2_pos", (0.0, 0.28, 0.8))
        super().__init__(**kwargs)

    def maple_points(self) -> dict[str, np.ndarray]:
        name = self.obj.lower()
        return {
            name: self._body_pos(self.obj_body_id[self.obj]),
            "bin2": np.array(self.bin2_pos, dtype=float),
            f"{name}_target": np.array(self.target_bin_placements[self.object_id], dtype=float),
        }

    def maple_yaws(self) -> dict[str, float]:
        return {self.obj.lower(): self._body_yaw(self.obj_body_id[self.obj])}


class MaplePickPlaceCan(_MaplePickPlaceOne, PickPlaceCan):
    """PickPlaceCan: the can into its quadrant of bin 2."""

    point_names = ("can", "bin2", "can_target")
    yaw_names = ("can",)
    obj = "Can"


class MaplePickPlaceBread(_MaplePickPlaceOne, PickPlaceBread):
    """PickPlaceBread (issue #15's transfer target): the loaf into its own quadrant of bin 2,
    the same bins as PickPlaceCan."""

    point_names = ("bread", "bin2", "bread_target")
    yaw_names = ("bread",)
    obj = "Bread"


class MapleNutAssemblyRound(MapleTask, NutAssemblyRound):
    """NutAssemblyRound (robosuite's pegs). `round_nut` is the nut's body centre,
    `round_nut_handle` its handle site, `round_peg` the round peg's base."""

    point_names = ("round_nut", "round_nut_handle", "round_peg")
    yaw_names = ("round_nut",)
    peg_x = 0.05
    peg_z = 0.80

    def _load_model(self) -> None:
        super()._load_model()
        for name in ("peg1", "peg2"):
            body = self.model.worldbody.find(f".//body[@name='{name}']")
            x, y, z = (float(v) for v in body.get("pos").split())
            body.set("pos", f"{self.peg_x} {y} {self.peg_z}")

    def _setup_references(self) -> None:
        super()._setup_references()
        nut = self.nuts[self.nut_id]
        self._maple_nut_body = self.obj_body_id[nut.name]
        self._maple_handle_site = self.sim.model.site_name2id(nut.important_sites["handle"])

    def maple_points(self) -> dict[str, np.ndarray]:
        return {
            "round_nut": self._body_pos(self._maple_nut_body),
            "round_nut_handle": np.array(self.sim.data.site_xpos[self._maple_handle_site]),
            "round_peg": self._body_pos(self.peg2_body_id),
        }

    def maple_yaws(self) -> dict[str, float]:
        return {"round_nut": self._body_yaw(self._maple_nut_body)}


class MapleWipe(MapleTask, Wipe):
    """Wipe with 150 markers. `unwiped_centroid` (and `unwiped_nearest`, the unwiped marker
    nearest the end effector in xy) are absent when every marker is wiped, so an affordance
    group on them scores 0 then (the reference's empty set)."""

    point_names = ("unwiped_centroid", "unwiped_nearest")
    task_config = {
        **DEFAULT_WIPE_CONFIG,
        "num_markers": 150,
        "table_offset": [0.05, 0.0, 0.8],
        "early_terminations": False,
    }

    def __init__(self, **kwargs) -> None:
        kwargs.setdefault("task_config", dict(self.task_config))
        super().__init__(**kwargs)

    def _setup_references(self) -> None:
        super()._setup_references()
        model = self.sim.model
        self._maple_markers = list(self.model.mujoco_arena.markers)
        self._maple_marker_ids = np.array(
            [model.body_name2id(m.root_body) for m in self._maple_markers]
        )
        self._maple_corner_ids: dict[tuple, list[int]] = {}

    # With `lean_task_code` (the lean loop's), the marker test and the unwiped centroid below
    # run on all markers at once (numpy, cached body ids) instead of robosuite's per-marker Python,
    # which was a third of a lean Wipe step. The results are robosuite's exactly:
    # `_get_active_markers` prunes with a vectorised test and a margin far above its
    # rounding, then decides each remaining marker with robosuite's own scalar arithmetic;
    # `_get_wipe_information` sums the same positions in the same order.

    _LEAN_MARGIN = 1e-9
    """Slack of the vectorised pre-test (its rounding differs from robosuite's by ~1e-16)."""

    def _get_active_markers(self, c_geoms):
        if not self.lean_task_code:
            return super()._get_active_markers(c_geoms)
        if self.sim.data.ncon == 0:
            return []
        key = tuple(c_geoms[:4])
        ids = self._maple_corner_ids.get(key)
        if ids is None:
            ids = self._maple_corner_ids[key] = [self.sim.model.geom_name2id(g) for g in key]
        data = self.sim.data
        c1, c2, c3, c4 = (np.array(data.geom_xpos[i]) for i in ids)
        v1 = c1 - c2
        v1 /= np.linalg.norm(v1)
        v2 = c4 - c2
        v2 /= np.linalg.norm(v2)
        n = np.cross(v1, v2)
        n /= np.linalg.norm(n)
        # corners in the plane's frame, in robosuite's order (t1, t2, t4, t3)
        corners = [np.array([np.dot(c - c2, v1), np.dot(c - c2, v2)]) for c in (c1, c2, c4, c3)]
        pos = data.body_xpos[self._maple_marker_ids]
        v = pos - c2
        dist = v @ n
        eps = self._LEAN_MARGIN
        near = (dist > -eps) & (dist < 0.02 + eps)
        if not near.any():
            return []
        proj = pos - dist[:, None] * n
        pp = np.stack([(proj - c2) @ v1, (proj - c2) @ v2], axis=1)
        inside = near.copy()
        for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
            inside &= (b[0] - a[0]) * (pp[:, 1] - a[1]) - (pp[:, 0] - a[0]) * (b[1] - a[1]) < eps
        active = []
        for i in np.flatnonzero(inside):  # robosuite's own test on the few left
            if _in_wiper(np.array(pos[i]), c2, v1, v2, n, corners):
                active.append(self._maple_markers[i])
        return active

    def _get_wipe_information(self):
        if not self.lean_task_code:
            return super()._get_wipe_information()
        mean_pos_to_things_to_wipe = np.zeros(3)
        wipe_centroid = np.zeros(3)
        max_radius = 0
        if len(self.wiped_markers) < self.num_markers:
            pos = self._unwiped_positions()
            if len(pos):
                # a row-wise reduction over axis 0 adds the rows in order, as robosuite's loop
                wipe_centroid = np.add.reduce(pos, axis=0) / len(pos)
            arms = self.robots[0].arms
            to_centroid = [wipe_centroid - self._get_eef_xpos(arm) for arm in arms]
            mean_pos_to_things_to_wipe = to_centroid[
                np.argmin([np.linalg.norm(x) for x in to_centroid])
            ]
            if len(pos):
                max_radius = np.max(np.linalg.norm(pos - wipe_centroid, axis=1))
        return max_radius, wipe_centroid, mean_pos_to_things_to_wipe

    def _unwiped_positions(self) -> np.ndarray:
        """World positions of the markers not yet wiped, in the arena's order (k x 3)."""
        wiped = set(self.wiped_markers)
        keep = [i for i, m in enumerate(self._maple_markers) if m not in wiped]
        return self.sim.data.body_xpos[self._maple_marker_ids[keep]]

    def maple_points(self) -> dict[str, np.ndarray]:
        pos = self._unwiped_positions()
        if not len(pos):
            return {}
        eef = self.sim.data.site_xpos[self.robots[0].eef_site_id["right"]]
        nearest = pos[int(np.argmin(np.sum((pos[:, :2] - eef[:2]) ** 2, axis=1)))]
        return {"unwiped_centroid": pos.mean(axis=0), "unwiped_nearest": np.array(nearest)}

    def maple_wiped_fraction(self) -> float:
        return len(self.wiped_markers) / max(1, len(self._maple_markers))


def _in_wiper(marker_pos, c2, v1, v2, n, corners) -> bool:
    """robosuite 1.5.2's per-marker test of `Wipe._get_active_markers`, its arithmetic in its
    order: within 2 cm above the wiper's plane and inside its four corners."""
    v = marker_pos - c2
    dist = np.dot(v, n)
    projected_point = np.array(marker_pos) - dist * n
    if not (dist > 0.0 and dist < 0.02):
        return False
    p = np.array([np.dot(projected_point - c2, v1), np.dot(projected_point - c2, v2)])

    def is_left(p0, p1, p2):
        return (p1[0] - p0[0]) * (p2[1] - p0[1]) - (p2[0] - p0[0]) * (p1[1] - p0[1])

    x, y, z, w = corners
    return (
        is_left(x, y, p) < 0
        and is_left(y, z, p) < 0
        and is_left(z, w, p) < 0
        and is_left(w, x, p) < 0
    )


TASKS: dict[str, type] = {
    "Lift": MapleLift,
    "Stack": MapleStack,
    "Door": MapleDoor,
    "PickPlaceCan": MaplePickPlaceCan,
    "PickPlaceBread": MaplePickPlaceBread,
    "NutAssemblyRound": MapleNutAssemblyRound,
    "Wipe": MapleWipe,
}
"""Spec task.env name -> maple's class (other names are looked up in robosuite's registry)."""
