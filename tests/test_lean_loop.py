"""The lean control loop against robosuite's own, on all eight tasks: the same torques at
every substep from the same state (`exact`: bit for bit; `fast`, the Cholesky OSC: within
1e-9 relative, ~1e-14 in practice), the same states and observations over random atomic
actions and a scripted plan's episode, and a clear refusal of what it does not reproduce."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
import robosuite

from maple_cli.envs import build_env, lean_loop
from maple_cli.envs.lean_loop import LeanLoop, LeanLoopUnsupported, check_supported
from maple_cli.plans import load_plan, run_episode
from maple_cli.spec import SpecError
from maple_cli.spec.loader import load_spec

ROOT = Path(__file__).resolve().parents[1]
TASKS = sorted(p.stem for p in (ROOT / "specs/plans").glob("*.yaml"))
"""Every shipped task with a scripted plan: the eight tasks of the paper."""
RANDOM_CALLS = 200


def env_for(task: str, loop: str):
    return build_env(
        load_spec(ROOT / f"specs/{task}.yaml", overrides=[f"task.control_loop={loop}"])
    )


@pytest.fixture(scope="module", params=TASKS)
def loops(request):
    """(task, {loop: PrimitiveEnv}) for robosuite's loop and both lean ones."""
    envs = {loop: env_for(request.param, loop) for loop in ("robosuite", "exact", "fast")}
    yield request.param, envs
    for env in envs.values():
        env.close()


def largest_torque_difference(env, calls: int, seed: int, retune=None) -> dict[str, float]:
    """Drive `env` (robosuite's loop) for `calls` random atomic calls; before each substep's
    mj_step2 both lean kernels ("exact" and "fast") compute the torques from the very state
    robosuite's controllers saw; the largest relative difference of each. Substep 0 (the
    policy step) is left to the command record of
    test_random_atomic_actions_keep_states_together: its torques cannot be recomputed from
    the same state without running the policy step (the gripper's command integrates) twice.
    `retune(controller)` changes robosuite's controller after the reset."""
    env.reset(seed)
    leans = {"exact": LeanLoop(env.env, exact=True), "fast": LeanLoop(env.env)}
    if retune is not None:  # after the lean loops are bound: they must read, not copy
        retune(env.env.robots[0].part_controllers["right"])
    sim = env.env.sim
    step2 = sim.step2
    n_substeps = leans["fast"].n_substeps
    worst, checked, substep = dict.fromkeys(leans, 0.0), 0, [0]

    def checked_step2() -> None:
        nonlocal checked
        if substep[0] % n_substeps:
            for name, lean in leans.items():
                lean.read_controller()  # as the lean loop does after its policy substep
                mine = lean.arm_torques()
                theirs = np.array(sim.data.ctrl[lean.act_ids])
                scale = max(float(np.max(np.abs(theirs))), 1e-12)
                worst[name] = max(worst[name], float(np.max(np.abs(mine - theirs))) / scale)
            checked += 1
        substep[0] += 1
        step2()

    sim.step2 = checked_step2
    try:
        rng = np.random.default_rng(seed)
        for _ in range(calls):
            env.step(0, rng.uniform(-1, 1, env.max_param_dim))
    finally:
        sim.step2 = step2
    assert checked == calls * (n_substeps - 1)
    return worst


def test_torques_match_robosuite_at_every_substep(loops) -> None:
    """From robosuite's own state at each substep: the exact kernel's torques are robosuite's
    bit for bit, the fast kernel's within the 1e-9 relative asked (measured: ~1e-14)."""
    task, envs = loops
    worst = largest_torque_difference(envs["robosuite"], 30, seed=11)
    assert worst["exact"] == 0.0, f"{task}: exact kernel differs by {worst['exact']:.3g}"
    assert worst["fast"] <= 1e-9, f"{task}: largest relative torque difference {worst['fast']:.3g}"


def test_fast_kernel_falls_back_to_robosuites_maths_when_ill_conditioned() -> None:
    """A Jacobian row of zeros (a singular J M^-1 J^T, as at a kinematic singularity): the
    Cholesky kernel declines and the substep takes robosuite's pseudo-inverse maths, bit for
    bit, instead of dividing by a zero pivot."""
    env = env_for("lift", "robosuite")
    try:
        env.reset(0)
        env.step(0, np.zeros(env.max_param_dim))
        lean = LeanLoop(env.env)
        lean.read_controller()
        m, d = lean.model, lean.data
        mujoco.mj_jacSite(m, d, lean.jacp, lean.jacr, lean.site)
        mujoco.mj_fullM(m, lean.full_m, d.qM)
        lean.jacr[2] = 0.0
        args = (d.qpos, d.qvel, d.qfrc_bias, d.site_xpos[lean.site],
                d.site_xmat[lean.site].reshape(3, 3))  # fmt: skip
        exact_params = lean.params.copy()
        exact_params[25 + lean.n_dofs] = 1.0
        fast = lean_loop._osc_torques(lean.work, lean.ids, lean.params, *args)
        exact = lean_loop._osc_torques(lean.work, lean.ids, exact_params, *args)
        assert np.all(np.isfinite(fast))
        np.testing.assert_array_equal(fast, exact)
        lean.jacr[2] = 1e-3  # well-conditioned again: the fast kernel
        fast = lean_loop._osc_torques(lean.work, lean.ids, lean.params, *args)
        exact = lean_loop._osc_torques(lean.work, lean.ids, exact_params, *args)
        np.testing.assert_allclose(fast, exact, rtol=1e-9)
    finally:
        env.close()


def test_gains_and_coupling_are_read_from_robosuites_controller() -> None:
    """Another kp, damping and coupled position/orientation on robosuite's controller: the
    lean loop follows (it reads them; nothing is copied at build time)."""

    def retune(arm) -> None:
        arm.kp = arm.kp * np.array([0.5, 0.7, 0.9, 1.1, 1.3, 1.5])
        arm.kd = 2 * np.sqrt(arm.kp) * 0.8
        arm.uncoupling = False

    env = env_for("lift", "robosuite")
    try:
        largest_torque_difference(env, 10, seed=3)
        default_qpos = env.env.sim.data.qpos.copy()
        worst = largest_torque_difference(env, 10, seed=3, retune=retune)
        assert worst["fast"] <= 1e-9
        # the retuned controller really acts otherwise
        assert np.max(np.abs(env.env.sim.data.qpos - default_qpos)) > 1e-3
    finally:
        env.close()


def test_random_atomic_actions_keep_states_together(loops, monkeypatch) -> None:
    """200 random atomic calls (with a reset where the budget runs out), the three loops in
    lockstep. Exact against robosuite's: the commands of every substep (the policy
    substep's included), and every call's qpos, qvel, observation vector, reward and
    success, bit for bit (stricter than the 1e-9 asked). Fast against robosuite's: qpos and
    qvel within 1e-9 at every call (measured: <= 1e-12), rewards within 1e-9 relative, the
    same success and episode ends."""
    task, envs = loops
    a, b, c = envs["robosuite"], envs["exact"], envs["fast"]
    ctrl_a, ctrl_b = [], []
    sim = a.env.sim  # robosuite's loop calls sim.step2: record data.ctrl just before it
    monkeypatch.setattr(
        sim, "step2", lambda real=sim.step2: (ctrl_a.append(sim.data.ctrl.copy()), real())[1]
    )
    exact_data = b.env.sim.data._data

    def step2(m, d) -> None:  # the lean loops call mujoco.mj_step2 themselves
        if d is exact_data:
            ctrl_b.append(np.array(d.ctrl))
        mujoco.mj_step2(m, d)

    used = ("mj_step1", "mj_step2", "mj_step", "mj_forward", "mj_jacSite", "mj_fullM")
    spy = SimpleNamespace(**{f: getattr(mujoco, f) for f in used})
    spy.mj_step2 = step2
    monkeypatch.setattr(lean_loop, "mujoco", spy)
    rng = np.random.default_rng(0)
    oa, ob, _ = a.reset(7), b.reset(7), c.reset(7)
    np.testing.assert_array_equal(oa, ob)
    for k in range(RANDOM_CALLS):
        params = rng.uniform(-1, 1, a.max_param_dim)
        ra, rb, rc = a.step(0, params), b.step(0, params), c.step(0, params)
        da, db, dc = a.env.sim.data, b.env.sim.data, c.env.sim.data
        np.testing.assert_array_equal(da.qpos, db.qpos, err_msg=f"{task} call {k}")
        np.testing.assert_array_equal(da.qvel, db.qvel)
        np.testing.assert_array_equal(ra[0], rb[0])
        assert (ra[1], ra[3]["task_success"]) == (rb[1], rb[3]["task_success"])
        np.testing.assert_allclose(dc.qpos, da.qpos, rtol=0, atol=1e-9, err_msg=f"{task} {k}")
        np.testing.assert_allclose(dc.qvel, da.qvel, rtol=0, atol=1e-9, err_msg=f"{task} {k}")
        assert rc[1] == pytest.approx(ra[1], rel=1e-9, abs=1e-12)
        assert (ra[2], ra[3]["task_success"]) == (rc[2], rc[3]["task_success"])
        if ra[2]:
            a.reset(100 + k), b.reset(100 + k), c.reset(100 + k)
    assert len(ctrl_a) == len(ctrl_b) == RANDOM_CALLS * LeanLoop(b.env).n_substeps
    np.testing.assert_array_equal(np.array(ctrl_a), np.array(ctrl_b))


def plan_trace(env, task: str):
    """(qpos after every atomic step, EpisodeResult) of the task's plan, seed 0."""
    env.reset(0)  # the plan's expressions are checked against a live state
    plan = load_plan(ROOT / f"specs/plans/{task}.yaml", env)
    trace = []
    with env.watching(lambda: trace.append(env.env.sim.data.qpos.copy())):
        res = run_episode(env, plan, seed=0)
    return np.array(trace), res


def test_scripted_plan_episode_is_the_same(loops) -> None:
    """A scripted plan's episode (seed 0): the same calls and outcome under all three loops;
    under the exact loop the same states and reward bit for bit. (The fast loop's states
    stay within ~1e-13 of robosuite's on six tasks and 3e-8 on Stack; Cleanup's pushed
    objects let 1e-14 grow to centimetres by the episode's end with the same success, as a
    1e-14 nudge to robosuite's own start does: bench/plan_sensitivity.py.)"""
    task, envs = loops
    qa, res_a = plan_trace(envs["robosuite"], task)
    for lean in ("exact", "fast"):
        qb, res_b = plan_trace(envs[lean], task)
        assert (res_a.success, res_a.sketch) == (res_b.success, res_b.sketch), lean
        if lean == "exact":
            np.testing.assert_array_equal(qa, qb)
            assert res_a.task_reward == res_b.task_reward


def test_unsupported_controller_is_refused() -> None:
    """robosuite's default (delta, base-frame) OSC is not what the lean loop reproduces."""
    env = robosuite.make(
        "Lift", robots="Panda", has_renderer=False, has_offscreen_renderer=False,
        use_camera_obs=False,
    )  # fmt: skip
    try:
        with pytest.raises(LeanLoopUnsupported, match="absolute world-frame"):
            check_supported(env)
    finally:
        env.close()


def test_task_overriding_pre_action_is_a_spec_error(tmp_path, monkeypatch) -> None:
    """A task of one's own that changes robosuite's substep hook cannot take the lean loop:
    a located spec error that names the switch, and the robosuite loop still runs it."""
    (tmp_path / "lean_probe_task.py").write_text(
        "from maple_cli.envs.tasks import MapleLift\n"
        "class LeanProbeLift(MapleLift):\n"
        "    def _pre_action(self, action, policy_step=False):\n"
        "        super()._pre_action(action, policy_step)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    sets = ["task.env=LeanProbeLift", "task.module=lean_probe_task"]
    with pytest.raises(SpecError, match=r"task.control_loop: fast cannot drive LeanProbeLift"):
        build_env(load_spec(ROOT / "specs/lift.yaml", overrides=sets))
    env = build_env(
        load_spec(ROOT / "specs/lift.yaml", overrides=[*sets, "task.control_loop=robosuite"])
    )
    try:
        env.step(0, np.zeros(env.max_param_dim))
    finally:
        env.close()
