"""A lean `env.step` for our tasks: robosuite 1.5.2's own control step, minus its overhead.

robosuite runs, for each of the 50 MuJoCo substeps of a 10 Hz control step, a stack of
Python objects (robot -> composite controller -> OSC and gripper controllers) that rebuilds
what cannot change inside the step: action limits, site ids, four fresh Jacobians and a full
nv x nv mass matrix per controller (the gripper's controller builds one too and never uses
it). That stack is about 80% of a control step; physics is about 13%.

`LeanLoop.step(action)` does what `MujocoEnv.step` does, in the same order. With
`exact=True` (`task.control_loop: exact`) it does so with the same floating-point
operations, so the state trajectory is robosuite's, bit for bit; by default (`fast`) the
OSC's matrix inverses are Cholesky solves, 4x cheaper, whose torques agree with robosuite's
to ~1e-14 from the same state (contact-rich episodes can let such differences grow, as any
change of BLAS would: tests/test_lean_loop.py measures both):

- substep 0 (the policy step) is `FixedBaseRobot.control(action, policy_step=True)`: the
  OSC goal and torques here (`policy_control`, robosuite's own maths, including its skipped
  `update()` on the first step after a reset), the gripper's `format_action` (it integrates
  the grip state) and controller, and the proprioceptive histories some tasks read (Wipe's
  force and acceleration terms) as robosuite's own code and lines;
- substeps 1..49 compute the arm torques in one compiled call: OSC_POSE with absolute world
  goals (`torques = J^T Lambda (kp e - kd v) + bias + nullspace`: robosuite's own jitted
  `orientation_error`, `opspace_matrices` and `nullspace_torques` when exact, else
  `_osc_solve`), clipped to the actuators' ranges, from preallocated arrays. The gripper's
  actuator command is constant within a control step (robosuite recomputes the same value
  every substep) and stays in `data.ctrl`;
- observables are sampled on robosuite's schedule (one timer shared by observables that have
  the same rate and no delay), then the reward, `_post_action` and the observation dict are
  robosuite's (a task may carry an exact, faster version of its per-step code, which
  PrimitiveEnv switches on with this loop through the task's `lean_task_code` flag:
  MapleWipe's marker test, see maple_cli.envs.tasks).

The goal, gains, nullspace posture and coupling are read from robosuite's controller after
each policy substep, and the torque limits from the model's actuator ranges (as robosuite
clips them) at every reset, so a changed controller config cannot silently diverge; a
configuration this loop does not reproduce (another controller type, a moving base, a
delta or base-frame input, interpolators, variable impedance) is refused when the loop is
built. The physics is unchanged: the same timestep, substeps, solver and control rate.

One difference in robosuite's objects, not in the simulation: robosuite's arm controller
keeps the state its last `update()` read (reference pose, Jacobians, mass matrix). After a
lean step that is the policy substep's state, after robosuite's the last substep's. Nothing
reads it between steps (its `new_update` flag makes the next policy substep refresh it), but
a task of one's own that reads `controller.ref_pos` in its reward would see the difference.
"""

from __future__ import annotations

import inspect

import mujoco
import numba
import numpy as np
import robosuite.utils.transform_utils as T
from robosuite.controllers.composite.composite_controller import CompositeController
from robosuite.controllers.parts.arm.osc import OperationalSpaceController
from robosuite.controllers.parts.gripper.simple_grip import SimpleGripController
from robosuite.environments.base import MujocoEnv
from robosuite.environments.robot_env import RobotEnv
from robosuite.robots.fixed_base_robot import FixedBaseRobot
from robosuite.utils.control_utils import nullspace_torques, opspace_matrices, orientation_error
from robosuite.utils.observables import NO_DELAY
from scipy.spatial.transform import Rotation


@numba.njit(cache=True)
def _osc_core(
    mass, j_full, j_pos, j_ori, ref_pos, ref_ori, ref_pos_vel, ref_ori_vel, base_vel_pos,
    base_vel_ori, bias, joint_pos, joint_vel, goal_pos, goal_ori, kp, kd, initial_joint,
    uncouple,
):  # fmt: skip
    """robosuite's `OperationalSpaceController.run_controller` for absolute world goals (no
    interpolator, fixed impedance): the same operations in the same order, calling
    robosuite's own jitted `orientation_error`, `opspace_matrices` and `nullspace_torques`,
    so the torques are bit-identical (tests/test_lean_loop.py). Unclipped."""
    vel_pos_err = -(ref_pos_vel - base_vel_pos)
    vel_ori_err = -(ref_ori_vel - base_vel_ori)
    ori_err = orientation_error(goal_ori, ref_ori)
    desired_force = np.multiply(goal_pos - ref_pos, kp[0:3]) + np.multiply(vel_pos_err, kd[0:3])
    desired_torque = np.multiply(ori_err, kp[3:6]) + np.multiply(vel_ori_err, kd[3:6])
    lambda_full, lambda_pos, lambda_ori, nullspace = opspace_matrices(mass, j_full, j_pos, j_ori)
    if uncouple:
        wrench = np.concatenate(
            (np.dot(lambda_pos, desired_force), np.dot(lambda_ori, desired_torque))
        )
    else:
        wrench = np.dot(lambda_full, np.concatenate((desired_force, desired_torque)))
    torques = np.dot(j_full.T, wrench) + bias
    torques += nullspace_torques(mass, nullspace, initial_joint, joint_pos, joint_vel)
    return torques


@numba.njit(cache=True)
def _arm_state(jacp, jacr, full_m, dof_ids, qpos_ids, qpos, qvel, qfrc_bias):
    """What robosuite's `Controller.update` reads for the arm, from MuJoCo's arrays (after
    mj_step1, mj_jacSite and mj_fullM): its Jacobian columns, the site's velocities, the
    joint state, gravity compensation and the arm's mass block, Fortran-ordered as
    robosuite's fancy indexing leaves it (numba's inverse takes another LAPACK path for a
    C-ordered block: 1e-14 apart)."""
    n = dof_ids.shape[0]
    j_pos, j_ori, j_full = np.empty((3, n)), np.empty((3, n)), np.empty((6, n))
    for r in range(3):
        for c in range(n):
            j_pos[r, c] = jacp[r, dof_ids[c]]
            j_ori[r, c] = jacr[r, dof_ids[c]]
    j_full[:3] = j_pos
    j_full[3:] = j_ori
    mass = np.empty((n, n)).T
    bias, joint_pos, joint_vel = np.empty(n), np.empty(n), np.empty(n)
    for r in range(n):
        for c in range(n):
            mass[r, c] = full_m[dof_ids[r], dof_ids[c]]
        bias[r] = qfrc_bias[dof_ids[r]]
        joint_pos[r] = qpos[qpos_ids[r]]
        joint_vel[r] = qvel[dof_ids[r]]
    return (
        mass,
        j_full,
        j_pos,
        j_ori,
        np.dot(jacp, qvel),
        np.dot(jacr, qvel),
        bias,
        joint_pos,
        joint_vel,
    )


_JOINT_KP = float(inspect.signature(nullspace_torques.py_func).parameters["joint_kp"].default)
"""The nullspace posture gain robosuite's OSC uses (it calls `nullspace_torques` with its
default)."""

_PIVOT_FLOOR = 1e-10
"""A Cholesky pivot below this fraction of its diagonal entry means a matrix conditioned
worse than ~1e10 (an arm near a kinematic singularity), where the solves' rounding (about
the condition number x 1e-16) could leave the 1e-9 agreement with robosuite's pseudo-
inverses: the substep falls back to robosuite's own maths."""


@numba.njit(cache=True)
def _cholesky_solve(a, b) -> bool:
    """Solve a x = b for the symmetric positive definite a (n x n, only read), b (n x m)
    overwritten with x; False (b undefined) if a pivot falls below `_PIVOT_FLOOR`. Loops, not
    LAPACK: at n <= 7 numba's LAPACK wrappers cost more than the arithmetic."""
    n, m = b.shape
    lower = np.zeros((n, n))
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= lower[j, k] * lower[j, k]
        if not s > _PIVOT_FLOOR * a[j, j]:
            return False
        d = np.sqrt(s)
        lower[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= lower[i, k] * lower[j, k]
            lower[i, j] = s / d
    for c in range(m):
        for i in range(n):  # forward: lower y = b
            s = b[i, c]
            for k in range(i):
                s -= lower[i, k] * b[k, c]
            b[i, c] = s / lower[i, i]
        for i in range(n - 1, -1, -1):  # back: lower^T x = y
            s = b[i, c]
            for k in range(i + 1, n):
                s -= lower[k, i] * b[k, c]
            b[i, c] = s / lower[i, i]
    return True


@numba.njit(cache=True)
def _osc_solve(
    mass, j_full, ref_pos, ref_ori, ref_pos_vel, ref_ori_vel, bias, joint_pos, joint_vel,
    goal_pos, goal_ori, kp, kd, initial_joint, uncouple, torques,
):  # fmt: skip
    """`_osc_core`'s torques (fixed base: the base velocity is zero) with Cholesky solves in
    place of robosuite's inverse and three SVD pseudo-inverses, and the nullspace projection
    applied to the posture torque (`N^T p = p - J^T Lambda J M^-1 p`) instead of built as a
    matrix. The same quantities, 4x cheaper; the torques agree with robosuite's to ~1e-14
    relative (tests/test_lean_loop.py), not bit for bit. Writes `torques`; False where a
    matrix is too ill-conditioned to trust the solves (see `_PIVOT_FLOOR`)."""
    ori_err = orientation_error(goal_ori, ref_ori)
    desired = np.empty((6, 1))
    for i in range(3):
        desired[i, 0] = (goal_pos[i] - ref_pos[i]) * kp[i] + (-ref_pos_vel[i]) * kd[i]
        desired[3 + i, 0] = ori_err[i] * kp[3 + i] + (-ref_ori_vel[i]) * kd[3 + i]
    m_inv_jt = np.ascontiguousarray(j_full.T)  # becomes M^-1 J^T (n x 6)
    if not _cholesky_solve(mass, m_inv_jt):
        return False
    lambda_inv = np.dot(j_full, m_inv_jt)  # J M^-1 J^T (6 x 6); its blocks are Jx's and Jr's
    wrench = desired  # solved in place (the solves only read their matrix)
    if uncouple:
        ok = _cholesky_solve(lambda_inv[:3, :3], wrench[:3])
        ok = ok and _cholesky_solve(lambda_inv[3:, 3:], wrench[3:])
    else:
        ok = _cholesky_solve(lambda_inv, wrench)
    joint_kv = np.sqrt(_JOINT_KP) * 2
    # mass is symmetric and Fortran-ordered (see _arm_state): mass.T is the C-ordered view
    posture = np.dot(mass.T, _JOINT_KP * (initial_joint - joint_pos) - joint_kv * joint_vel)
    projected = np.dot(posture, m_inv_jt).reshape((6, 1))  # J M^-1 p
    ok = ok and _cholesky_solve(lambda_inv, projected)  # Lambda J M^-1 p
    if not ok:
        return False
    torques[:] = np.dot(wrench.reshape(6), j_full) + bias
    torques += posture - np.dot(projected.reshape(6), j_full)
    return True


@numba.njit(cache=True)
def _osc_torques(work, ids, params, qpos, qvel, qfrc_bias, site_pos, site_mat):
    """One OSC substep from MuJoCo's arrays: `_arm_state`, `_osc_solve` (or, where it
    declines, robosuite's maths in `_osc_core`) and `robot.control`'s clipping to the
    actuators' ranges, in one compiled call. Few arguments on purpose: a numba call costs
    about 0.5 us per argument, and this runs 49 times a control step.

    work: the site's Jacobians (3 x nv each) and the full mass matrix (nv x nv), flat, as
    mj_jacSite and mj_fullM wrote them; ids: the arm's dof ids then its qpos ids; params:
    goal position (3), goal orientation (3 x 3), kp (6), kd (6), nullspace posture (n),
    uncoupling flag (1), exact flag (1: robosuite's maths always), torque limits low (n)
    and high (n), set once per control step."""
    nv = qvel.shape[0]
    jacp = work[: 3 * nv].reshape((3, nv))
    jacr = work[3 * nv : 6 * nv].reshape((3, nv))
    full_m = work[6 * nv :].reshape((nv, nv))
    n = ids.shape[0] // 2
    dof_ids, qpos_ids = ids[:n], ids[n:]
    mass, j_full, j_pos, j_ori, pos_vel, ori_vel, bias, joint_pos, joint_vel = _arm_state(
        jacp, jacr, full_m, dof_ids, qpos_ids, qpos, qvel, qfrc_bias
    )
    goal_pos, goal_ori = params[0:3], params[3:12].reshape((3, 3))
    kp, kd = params[12:18], params[18:24]
    initial_joint = params[24 : 24 + n]
    uncouple, exact = params[24 + n] != 0.0, params[25 + n] != 0.0
    low, high = params[26 + n : 26 + 2 * n], params[26 + 2 * n : 26 + 3 * n]
    torques = np.empty(n)
    if exact or not _osc_solve(
        mass, j_full, site_pos, site_mat, pos_vel, ori_vel, bias, joint_pos, joint_vel,
        goal_pos, goal_ori, kp, kd, initial_joint, uncouple, torques,
    ):  # fmt: skip
        zero = np.zeros(3)
        torques = _osc_core(
            mass, j_full, j_pos, j_ori, site_pos, site_mat, pos_vel, ori_vel, zero, zero,
            bias, joint_pos, joint_vel, goal_pos, goal_ori, kp, kd, initial_joint, uncouple,
        )  # fmt: skip
    return np.minimum(np.maximum(torques, low), high)


_ZERO3 = np.zeros(3)
"""The arm base's velocity, which robosuite subtracts: a base welded to the world
(check_supported) has an all-zero Jacobian, so it is exactly zero."""


def _push_histories(robot, action: np.ndarray) -> None:
    """The end of robosuite 1.5.2's `FixedBaseRobot.control` on a policy step, line for line:
    the proprioceptive histories (joint positions, actions, end-effector force/torque, pose,
    velocity and the smoothed acceleration Wipe penalises)."""
    robot.recent_qpos.push(robot._joint_positions)
    robot.recent_actions.push(action)
    robot.recent_torques.push(robot.torques)
    for arm in robot.arms:
        controller = robot.part_controllers[arm]
        robot.recent_ee_forcetorques[arm].push(
            np.concatenate((robot.ee_force[arm], robot.ee_torque[arm]))
        )
        robot.recent_ee_pose[arm].push(
            np.concatenate((controller.ref_pos, T.mat2quat(controller.ref_ori_mat)))
        )
        robot.recent_ee_vel[arm].push(
            np.concatenate((controller.ref_pos_vel, controller.ref_ori_vel))
        )
        robot.recent_ee_vel_buffer[arm].push(
            np.concatenate((controller.ref_pos_vel, controller.ref_ori_vel))
        )
        diffs = np.vstack(
            [
                robot.recent_ee_acc[arm].current,
                robot.control_freq * np.diff(robot.recent_ee_vel_buffer[arm].buf, axis=0),
            ]
        )
        ee_acc = np.array(
            [np.convolve(col, np.ones(10) / 10.0, mode="valid")[0] for col in diffs.transpose()]
        )
        robot.recent_ee_acc[arm].push(ee_acc)


class LeanLoopUnsupported(ValueError):
    """The robosuite env's configuration is one the lean loop does not reproduce."""


class LeanLoop:
    """`env.step` for one robosuite ManipulationEnv with a single fixed-base arm on OSC_POSE."""

    def __init__(self, env, exact: bool = False) -> None:
        self.env = env
        self.exact = exact
        """True: robosuite's own OSC maths in every substep (bit-identical states); False:
        `_osc_solve`'s Cholesky solves (torques within ~1e-14, 4x cheaper)."""
        check_supported(env)
        self._bind()

    # -- binding ---------------------------------------------------------------------------
    def _bind(self) -> None:
        """(Re)bind to the env's sim and controller objects: robosuite rebuilds the
        controllers at every reset, so `reset()` calls this."""
        env = self.env
        robot = env.robots[0]
        self.robot = robot
        self.arm: OperationalSpaceController = robot.part_controllers["right"]
        self.model = env.sim.model._model
        self.data = env.sim.data._data
        m, arm = self.model, self.arm
        self.n_substeps = int(env.control_timestep / env.model_timestep)
        self.action_dim = env.action_dim  # robosuite rebuilds the action limits to say this
        self.site = m.site(arm.ref_name).id
        n = self.n_dofs = len(arm.qvel_index)
        self.ids = np.asarray([*arm.qvel_index, *arm.qpos_index], dtype=np.int64)
        self.act_ids = np.asarray(robot._ref_actuators_indexes_dict["right"], dtype=np.int64)
        ctrlrange = m.actuator_ctrlrange[robot._ref_actuators_indexes_dict["right"]]
        self.params = np.zeros(26 + 3 * n)
        self.params[25 + n] = float(self.exact)
        self.params[26 + n : 26 + 2 * n] = ctrlrange[:, 0]
        self.params[26 + 2 * n :] = ctrlrange[:, 1]
        nv = m.nv
        self.work = np.zeros(6 * nv + nv * nv)
        self.jacp = self.work[: 3 * nv].reshape(3, nv)
        self.jacr = self.work[3 * nv : 6 * nv].reshape(3, nv)
        self.full_m = self.work[6 * nv :].reshape(nv, nv)
        d = self.data
        # the kernel's arguments as views of this MjData's arrays, made once per binding
        # (attribute access and row indexing cost ~1 us each, 49 times a control step)
        self._kernel_args = (
            self.work, self.ids, self.params, d.qpos, d.qvel, d.qfrc_bias,
            d.site_xpos[self.site], d.site_xmat[self.site].reshape(3, 3),
        )  # fmt: skip
        lo, k = int(self.act_ids[0]), len(self.act_ids)
        contiguous = np.array_equal(self.act_ids, np.arange(lo, lo + k))
        self._arm_ctrl = d.ctrl[lo : lo + k] if contiguous else None
        """The arm's actuators' slice of data.ctrl (a view), where their ids are a range."""
        self._bind_observables()

    def _bind_observables(self) -> None:
        """One shared timer for the enabled observables with the same rate and no delay
        (all of ours); None (robosuite's own per-observable update) for any other mix."""
        obs = [o for o in self.env._observables.values() if o.is_enabled()]
        rates = {o._sampling_timestep for o in obs}
        same = (
            len(rates) == 1
            and all(o._delayer is NO_DELAY for o in obs)
            and len({(o._time_since_last_sample, o._sampled, o._current_delay) for o in obs}) <= 1
        )
        self.observables = obs if same and obs else None

    def reset(self) -> None:
        """Call after every env.reset()."""
        self._bind()

    # -- the control step ------------------------------------------------------------------
    def policy_control(self, action: np.ndarray) -> None:
        """robosuite's `RobotEnv._pre_action(action, policy_step=True)` for our one robot,
        i.e. `FixedBaseRobot.control(action, policy_step=True)`, with the arm's part done
        here: the OSC's `set_goal` (absolute world goal; its `update()` when robosuite's
        `new_update` flag asks for one, so the stale state robosuite keeps on the first step
        after a reset is kept too) and `run_controller`. The gripper's controller, the
        composite controller's origin update and the proprioceptive histories (Wipe reads
        them) are robosuite's own code and lines, in robosuite's order."""
        robot, arm, d = self.robot, self.arm, self.data
        assert len(action) == self.action_dim, (
            f"environment got invalid action dimension -- expected {self.action_dim}, "
            f"got {len(action)}"
        )
        cc = robot.composite_controller
        cc.update_state()
        for part, controller in cc.part_controllers.items():
            start, end = cc._action_split_indexes[part]
            if controller is arm:
                if arm.new_update:
                    self._update_arm()
                arm.goal_pos = action[start : start + 3]
                arm.goal_ori = Rotation.from_rotvec(action[start + 3 : start + 6]).as_matrix()
            else:
                controller.set_goal(cc.grippers[part].format_action(action[start:end]))
        cc.update_state()
        applied = {}
        for part, controller in cc.part_controllers.items():
            if not robot._enabled_parts.get(part, False):
                continue
            if controller is arm:
                arm.torques = _osc_core(
                    arm.mass_matrix, arm.J_full, arm.J_pos, arm.J_ori, arm.ref_pos,
                    arm.ref_ori_mat, arm.ref_pos_vel, arm.ref_ori_vel, _ZERO3, _ZERO3,
                    d.qfrc_bias[arm.qvel_index], arm.joint_pos, arm.joint_vel, arm.goal_pos,
                    arm.goal_ori, arm.kp, arm.kd, arm.initial_joint, arm.uncoupling,
                )  # fmt: skip
                arm.new_update = True
                applied[part] = arm.torques
            else:
                applied[part] = controller.run_controller()
        ranges = self.model.actuator_ctrlrange
        for part, value in applied.items():
            ids = robot._ref_actuators_indexes_dict[part]
            d.ctrl[ids] = np.clip(value, ranges[ids, 0], ranges[ids, 1])
        _push_histories(robot, action)

    def _update_arm(self) -> None:
        """robosuite's `Controller.update()` for the arm (`lite_physics`: no forward)."""
        arm, m, d = self.arm, self.model, self.data
        if not arm.lite_physics:
            mujoco.mj_forward(m, d)
        mujoco.mj_jacSite(m, d, self.jacp, self.jacr, self.site)
        mujoco.mj_fullM(m, self.full_m, d.qM)
        n = self.n_dofs
        mass, j_full, j_pos, j_ori, pos_vel, ori_vel, _, joint_pos, joint_vel = _arm_state(
            self.jacp, self.jacr, self.full_m, self.ids[:n], self.ids[n:], d.qpos, d.qvel,
            d.qfrc_bias,
        )  # fmt: skip
        arm.ref_pos[:] = d.site_xpos[self.site]
        arm.ref_ori_mat[:, :] = d.site_xmat[self.site].reshape(3, 3)
        arm.ref_pos_vel[:] = pos_vel
        arm.ref_ori_vel[:] = ori_vel
        arm.J_pos[:, :] = j_pos
        arm.J_ori[:, :] = j_ori
        arm.J_full[:, :] = j_full
        arm.joint_pos, arm.joint_vel, arm.mass_matrix = joint_pos, joint_vel, mass
        arm.new_update = False

    def read_controller(self) -> None:
        """Goal, gains, nullspace posture and coupling from robosuite's controller, after its
        policy substep set them (nothing else changes them inside a control step)."""
        arm, p, n = self.arm, self.params, self.n_dofs
        p[0:3] = arm.goal_pos
        p[3:12] = np.ravel(arm.goal_ori)
        p[12:18] = arm.kp
        p[18:24] = arm.kd
        p[24 : 24 + n] = arm.initial_joint
        p[24 + n] = float(bool(arm.uncoupling))

    def arm_torques(self) -> np.ndarray:
        """The arm's OSC_POSE torques from the current MuJoCo state (after mj_step1) and the
        controller values `read_controller` took."""
        m, d = self.model, self.data
        mujoco.mj_jacSite(m, d, self.jacp, self.jacr, self.site)
        mujoco.mj_fullM(m, self.full_m, d.qM)
        return _osc_torques(*self._kernel_args)

    def _sample_all(self, obs: list) -> None:
        """Each observable's `update` sampling branch (its sensor, corrupter and filter)."""
        cache = self.env._obs_cache
        for o in obs:
            value = np.array(o._filter(o._corrupter(o._sensor(cache))))
            value = value[0] if len(value.shape) == 1 and value.shape[0] == 1 else value
            o._current_observed_value = value
            cache[o.name] = np.array(value)
            o._current_delay = o._delayer()

    def step(self, action: np.ndarray):
        """robosuite's `MujocoEnv.step(action)`: (observations, reward, done, info)."""
        env, m, d = self.env, self.model, self.data
        if env.done:
            raise ValueError("executing action in terminated episode")
        env.timestep += 1
        lite = env.lite_physics
        arm_lite = self.arm.lite_physics
        act_ids, arm_ctrl = self.act_ids, self._arm_ctrl
        obs = self.observables
        if obs is not None:
            # robosuite's Observable.update timer, run once for all (the same floats every
            # observable would compute), written back after the loop
            dt, period = env.model_timestep, obs[0]._sampling_timestep
            lead = obs[0]
            t, sampled, delay = lead._time_since_last_sample, lead._sampled, lead._current_delay
        for i in range(self.n_substeps):
            if lite:
                mujoco.mj_step1(m, d)
            else:
                mujoco.mj_forward(m, d)
            if i == 0:
                self.policy_control(action)
                self.read_controller()
            else:
                if not arm_lite:
                    mujoco.mj_forward(m, d)  # robosuite's controller update forwards itself
                if arm_ctrl is not None:
                    arm_ctrl[:] = self.arm_torques()
                else:
                    d.ctrl[act_ids] = self.arm_torques()
            if lite:
                mujoco.mj_step2(m, d)
            else:
                mujoco.mj_step(m, d)
            if obs is None:
                env._update_observables()
                continue
            t += dt
            if not sampled and period - delay >= t:
                self._sample_all(obs)
                sampled = True
            if t >= period:
                if not sampled:  # robosuite also prints a warning; impossible without delay
                    self._sample_all(obs)
                t %= period
                sampled = False
        if obs is not None:
            for o in obs:
                o._time_since_last_sample, o._sampled = t, sampled
        env.cur_time += env.control_timestep
        reward, done, info = env._post_action(action)
        if env.viewer is not None and env.renderer != "mujoco":
            env.viewer.update()
        obs = env.viewer._get_observations() if env.viewer_get_obs else env._get_observations()
        return obs, reward, done, info


def check_supported(env) -> None:
    """LeanLoopUnsupported unless env is a configuration the lean loop reproduces exactly:
    robosuite's own classes (a subclass may override what the loop re-implements), one
    fixed-base robot with an enabled arm on absolute world-frame OSC_POSE, robosuite's
    simple gripper controller, and robosuite's jitted control maths."""
    robots = getattr(env, "robots", None)
    if robots is None or len(robots) != 1:
        raise LeanLoopUnsupported("it drives exactly one robot")
    robot = robots[0]
    parts = robot.part_controllers
    arm, grip = parts.get("right"), parts.get("right_gripper")
    base = None
    if arm is not None and hasattr(arm, "naming_prefix"):
        m = env.sim.model._model
        base = m.site(f"{arm.naming_prefix}{arm.part_name}_center").id
    cls = type(env)
    checks = [
        (set(parts) <= {"right", "right_gripper"}, "it drives a single arm and its gripper"),
        (type(robot) is FixedBaseRobot, "the robot must be robosuite's FixedBaseRobot"),
        (type(robot.composite_controller) is CompositeController,
         "the robot must use robosuite's BASIC composite controller"),
        (type(arm) is OperationalSpaceController, "the arm must be on robosuite's OSC_POSE"),
        (robot._enabled_parts.get("right", False), "the arm must be enabled"),
        (lambda: (arm.input_type, arm.input_ref_frame) == ("absolute", "world"),
         "the OSC must take absolute world-frame goals"),
        (lambda: arm.use_ori and arm.impedance_mode == "fixed",
         "the OSC must control the orientation with fixed impedance"),
        (lambda: arm.interpolator_pos is None and arm.interpolator_ori is None,
         "the OSC must have no interpolators"),
        (lambda: arm.num_ref_sites == 1, "the OSC must track one site"),
        (grip is None or (type(grip) is SimpleGripController and grip.interpolator is None),
         "the gripper must be on robosuite's SimpleGripController without interpolator"),
        (lambda: m.body_weldid[m.site_bodyid[base]] == 0,
         "the robot's base must be welded to the world"),
        (all(hasattr(f, "py_func") for f in (orientation_error, opspace_matrices,
                                              nullspace_torques)),
         "robosuite's control maths must be jitted (robosuite.macros.ENABLE_NUMBA)"),
        (cls.step is MujocoEnv.step and cls._pre_action is RobotEnv._pre_action,
         f"{cls.__name__} overrides robosuite's step or _pre_action"),
    ]  # fmt: skip
    for ok, why in checks:
        if not (ok() if callable(ok) else ok):
            raise LeanLoopUnsupported(why)
