"""The atomic action and its maths: what primitives and the PAMDP speak to the arm.

robosuite 1.5.2's OSC_POSE takes, with `input_type: absolute` and `input_ref_frame: world`,
a world-frame position goal and a rotation-vector orientation goal per control step (it
clips nothing in that mode). Everything above it speaks the reference's atomic action:
`[dx, dy, dz, dyaw, grip]` (position_yaw) or `[dx, dy, dz, grip]` (position), one unit =
0.05 m and 0.5 rad per control step, measured from the end effector's current pose, like
the reference's delta OSC. The goal is clipped to the workspace's position limits here.

Orientation convention (the reference's, on the controller's grip site): with yaw `c` the
site's rotation is `Rx(pi) @ Rz(c)`: roll pi and pitch 0 (the gripper points down), and `c`
is the intrinsic z angle, i.e. a rotation of -c about world z. At robosuite's reset pose c is
about -pi/2, the middle of the reference's yaw range (-3.09, -0.05).

This module imports neither robosuite nor `maple_cli.envs`, so the primitive interpreter
can use it without pulling in the environments (imports run one way).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

POS_UNIT = 0.05
"""Metres per unit of atomic position action per control step (reference)."""
YAW_UNIT = 0.5
"""Radians per unit of atomic yaw action per control step (reference)."""
GRIP_DEADBAND = 0.1
"""|grip| below this holds the gripper; otherwise its sign closes (+) or opens (-)."""


def atomic_entries(mode: str, gripper: bool) -> tuple[str, ...]:
    """The atomic action's entries in order for a controller `mode` (position_yaw adds
    dyaw) with or without a gripper (grip last): the one rule for its size and names."""
    return (
        ("dx", "dy", "dz")
        + (("dyaw",) if mode == "position_yaw" else ())
        + (("grip",) if gripper else ())
    )


def quat_yaw(q_wxyz) -> float:
    """Yaw about world z of a MuJoCo (w, x, y, z) quaternion."""
    w, x, y, z = (float(v) for v in q_wxyz)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_of_quat(q_xyzw) -> float:
    """The yaw c of a grip-site quaternion (x, y, z, w), as logged per atomic step: what
    `ArmController.yaw` reads from the site's matrix (c is minus the world yaw)."""
    x, y, z, w = q_xyzw
    return -quat_yaw((w, x, y, z))


def wrap_angle(a: float) -> float:
    """Angle in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def down_rotvec(yaw: float) -> np.ndarray:
    """Rotation vector of Rx(pi) @ Rz(yaw): a rotation by pi about (cos(y/2), -sin(y/2), 0)."""
    h = 0.5 * yaw
    return np.array([math.pi * math.cos(h), -math.pi * math.sin(h), 0.0])


def rotvec_from_matrix(m: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix (used once per reset for the held orientation)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(m).as_rotvec()


class ArmController:
    """Maps atomic actions and absolute goals to robosuite actions for one robosuite env.

    `mode` position_yaw: roll/pitch held at (pi, 0), yaw commanded; position: the whole
    orientation held at its value after reset. `gripper` False: no grip entry (Wipe).
    """

    def __init__(
        self,
        env,
        mode: str,
        gripper: bool,
        limits_low: np.ndarray,
        limits_high: np.ndarray,
    ) -> None:
        self.env = env
        self.mode = mode
        self.has_yaw = mode == "position_yaw"
        self.gripper = gripper
        self.low = np.asarray(limits_low, dtype=float)
        self.high = np.asarray(limits_high, dtype=float)
        self.atomic_dim = len(atomic_entries(mode, gripper))
        self._site = env.robots[0].eef_site_id["right"]
        self._data = env.sim.data
        self._env_dim = env.action_dim
        self._held_rotvec = np.zeros(3)
        self._action = np.zeros(self._env_dim)

    # -- state -------------------------------------------------------------------------
    def reset(self) -> None:
        """Call after every env reset: re-binds sim data and captures the held orientation."""
        self._data = self.env.sim.data
        self._held_rotvec = rotvec_from_matrix(self.rot())

    def pos(self) -> np.ndarray:
        """Grip-site position (world), a copy."""
        return self._data.site_xpos[self._site].copy()

    def rot(self) -> np.ndarray:
        return self._data.site_xmat[self._site].reshape(3, 3)

    def yaw(self) -> float:
        """Current yaw c in the Rx(pi) Rz(c) convention: column x of the site is (cos c, -sin c)."""
        m = self._data.site_xmat[self._site]
        return math.atan2(-m[3], m[0])

    def quat_xyzw(self) -> np.ndarray:
        """Grip-site orientation as a unit quaternion (x, y, z, w), for logging."""
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, self._data.site_xmat[self._site])
        return np.array([q[1], q[2], q[3], q[0]])

    # -- commands ----------------------------------------------------------------------
    def atomic_to_env(self, a: np.ndarray) -> np.ndarray:
        """robosuite action for one atomic action (entries clipped to [-1, 1])."""
        a = np.clip(np.asarray(a, dtype=float), -1.0, 1.0)
        goal = self.pos() + POS_UNIT * a[:3]
        yaw = self.yaw() + YAW_UNIT * a[3] if self.has_yaw else None
        grip = a[-1] if self.gripper else 0.0
        return self.goal_to_env(goal, yaw, grip)

    def goal_to_env(self, goal: np.ndarray, yaw: float | None, grip: float) -> np.ndarray:
        """robosuite action for an absolute world goal, clipped to the position limits."""
        act = self._action
        act[:3] = np.minimum(np.maximum(goal, self.low), self.high)
        act[3:6] = down_rotvec(yaw) if (self.has_yaw and yaw is not None) else self._held_rotvec
        if self.gripper:
            act[6] = 0.0 if abs(grip) < GRIP_DEADBAND else math.copysign(1.0, grip)
        return act.copy()

    def toward(self, target: np.ndarray, yaw: float | None, grip: float) -> np.ndarray:
        """The atomic action that moves toward `target` (and `yaw`) as far as one step allows."""
        a = np.zeros(self.atomic_dim)
        a[:3] = np.clip((np.asarray(target) - self.pos()) / POS_UNIT, -1.0, 1.0)
        if self.has_yaw:
            a[3] = 0.0 if yaw is None else np.clip(wrap_angle(yaw - self.yaw()) / YAW_UNIT, -1, 1)
        if self.gripper:
            a[-1] = grip
        return a
