"""Our own tasks, Cleanup and PegInsertion, on the real robosuite 1.5 simulation.

Construction, seeded resets, stepping, offscreen rendering, and the reward and success tests
on hand-placed states (placed with qpos, then checked, and where the state is physically
possible, simulated for a moment to show it holds).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest
import robosuite
from robosuite.controllers import load_composite_controller_config

from maple_cli.envs import cleanup as C
from maple_cli.envs import peg_insertion as P

SCALE = 5.0


def make(name: str, seed: int = 0, render: bool = False):
    cfg = load_composite_controller_config(controller="BASIC", robot="Panda")
    return robosuite.make(
        name,
        robots="Panda",
        controller_configs=cfg,
        has_renderer=False,
        has_offscreen_renderer=render,
        use_camera_obs=False,
        hard_reset=False,
        control_freq=10,
        horizon=150,
        reward_shaping=True,
        reward_scale=SCALE,
        seed=seed,
    )


@pytest.fixture(scope="module")
def cleanup():
    env = make("Cleanup", render=True)
    env.reset()
    yield env
    env.close()


@pytest.fixture(scope="module")
def peg():
    env = make("PegInsertion", render=True)
    env.reset()
    yield env
    env.close()


def place(env, obj, pos, yaw: float = 0.0) -> None:
    """Put a free object at `pos` with `yaw`, at rest, and recompute the kinematics."""
    qpos = np.concatenate([np.asarray(pos, dtype=float), C.yaw_quat_wxyz(yaw)])
    env.sim.data.set_joint_qpos(obj.joints[0], qpos)
    env.sim.data.set_joint_qvel(obj.joints[0], np.zeros(6))
    env.sim.forward()


def settle(env, steps: int = 5) -> None:
    """Let physics run with the arm holding still (zero action, gripper open)."""
    a = np.zeros(env.action_dim)
    a[-1] = -1.0
    for _ in range(steps):
        env.step(a)


def object_state(env) -> np.ndarray:
    return np.array(env._get_observations(force_update=True)["object-state"])


# ----- construction, seeding, stepping, rendering -----
@pytest.mark.parametrize("name", ["Cleanup", "PegInsertion"])
def test_reset_reproducible_by_seed(name):
    a, b = make(name, seed=7), make(name, seed=7)
    try:
        a.reset()
        b.reset()
        np.testing.assert_allclose(object_state(a), object_state(b))  # same constructor seed
        a.rng, b.rng = np.random.default_rng(11), np.random.default_rng(11)
        a.reset()
        b.reset()
        np.testing.assert_allclose(object_state(a), object_state(b))
        np.testing.assert_allclose(
            a.sim.data.qpos[a.robots[0]._ref_joint_pos_indexes],
            b.sim.data.qpos[b.robots[0]._ref_joint_pos_indexes],
        )
        again = object_state(a)
        a.reset()
        assert np.abs(object_state(a) - again).max() > 1e-3, "a new episode places objects anew"
        a.rng = np.random.default_rng(11)
        a.reset()
        np.testing.assert_allclose(object_state(a), again)
    finally:
        a.close()
        b.close()


def test_cleanup_spawn_ranges_and_observations(cleanup):
    cleanup.rng = np.random.default_rng(1)
    for _ in range(10):
        obs = cleanup.reset()
        pts = cleanup.maple_points()
        for name in ("spam", "jello"):
            rel = pts[name][:2] - cleanup.table_offset[:2]
            assert C.SPAWN_X[0] - 1e-6 <= rel[0] <= C.SPAWN_X[1] + 1e-6
            assert C.SPAWN_Y[0] - 1e-6 <= rel[1] <= C.SPAWN_Y[1] + 1e-6
            np.testing.assert_allclose(obs[f"{name}_pos"], pts[name])
        assert np.linalg.norm(pts["spam"][:2] - pts["jello"][:2]) > 0.08
    assert obs["object-state"].shape == (14,)
    np.testing.assert_allclose(pts["corner_target"][:2], cleanup.table_offset[:2] + [-0.15, 0.15])
    assert set(cleanup.maple_yaws()) >= {"spam", "jello"}


def test_peg_observations_carry_alignment(peg):
    obs = peg.reset()
    t, d, cos = peg.alignment()
    np.testing.assert_allclose(obs["peg_alignment"], [t, d, cos])
    assert obs["object-state"].shape == (3 + 4 + 3 + 3 + 3,)
    yaw = peg.maple_yaws()["peg"]
    assert -np.pi / 2 - 3 * np.pi / 8 - 1e-6 <= yaw <= -np.pi / 2 + 3 * np.pi / 8 + 1e-6
    assert cos == pytest.approx(np.cos(yaw + np.pi / 2), abs=1e-3)
    np.testing.assert_allclose(peg.maple_points()["hole"], peg.table_offset + [0.0, -0.30, 0.10])


@pytest.mark.parametrize("fixture", ["cleanup", "peg"])
def test_step_moves_the_arm_and_renders(fixture, request):
    env = request.getfixturevalue(fixture)
    env.reset()
    start = env._get_observations(force_update=True)["robot0_eef_pos"].copy()
    a = np.zeros(env.action_dim)
    a[2] = 0.5  # OSC delta up
    for _ in range(5):
        obs, r, done, _ = env.step(a)
    assert obs["robot0_eef_pos"][2] > start[2] + 0.01
    assert np.isfinite(r) and 0.0 <= r <= SCALE
    img = env.sim.render(camera_name="frontview", width=128, height=128)
    assert img.shape == (128, 128, 3) and img.std() > 10
    red = (img[..., 0] > 150) & (img[..., 1] < 80) & (img[..., 2] < 80)
    assert red.sum() > 5, "the red object (spam / peg shaft) should be in view"


# ----- Cleanup: reward and success on hand-placed states -----
def test_cleanup_in_bin_and_success(cleanup):
    env = cleanup
    env.reset()
    b, corner = env.bin_pos, env.corner_target
    z_floor_top = b[2] + C.BIN_FLOOR_HALF[2]
    far = env.table_offset + [0.1, 0.1, C.JELLO_HALF[2]]

    place(env, env.spam, [b[0] + 0.03, b[1] - 0.05, z_floor_top + C.SPAM_HALF[2]], yaw=0.4)
    place(env, env.jello, far)
    assert env.spam_in_bin() and not env._check_success()
    pnp, push = env.staged_rewards()
    assert pnp == 1.0 and push < 0.6
    assert env.reward() == pytest.approx(SCALE * (1.0 + push) / 2)

    place(env, env.jello, [corner[0] + 0.05, corner[1] - 0.04, corner[2] + C.JELLO_HALF[2]])
    assert env._check_success()
    settle(env)  # a real resting state: physics keeps it solved
    assert env.spam_in_bin() and env._check_success()
    assert env.reward() > 0.8 * SCALE

    # spam outside the bin, next to it on the table; or carried high above it: not in the bin
    place(env, env.spam, [b[0] + 0.16, b[1], env.table_offset[2] + C.SPAM_HALF[2]])
    assert not env.spam_in_bin() and not env._check_success()
    assert env.staged_rewards()[0] < 0.35
    place(env, env.spam, [b[0], b[1], 0.95])
    assert not env.spam_in_bin()
    # jello just outside the success radius
    place(env, env.spam, [b[0], b[1], z_floor_top + C.SPAM_HALF[2]])
    place(env, env.jello, [corner[0] + 0.11, corner[1], corner[2] + C.JELLO_HALF[2]])
    assert env.spam_in_bin() and not env._check_success()


def test_cleanup_jello_too_wide_to_grasp(cleanup):
    assert 2 * min(C.JELLO_HALF[:2]) > 0.08 > 2 * min(C.SPAM_HALF[:2])


def test_cleanup_sparse_reward():
    env = make("Cleanup")
    try:
        env.reward_shaping = False
        assert env.reward() == 0.0
        b, corner = env.bin_pos, env.corner_target
        place(env, env.spam, [b[0], b[1], b[2] + 0.045])
        place(env, env.jello, [corner[0], corner[1], corner[2] + C.JELLO_HALF[2]])
        assert env.reward() == SCALE
    finally:
        env.close()


# ----- PegInsertion: reward and success on hand-placed states -----
def test_peg_inside_hole_succeeds(peg):
    env = peg
    env.reset()
    c = env.hole_pos
    rest_z = c[2] - P.HOLE_HALF + P.SHAFT_HALF[2]  # lying on the hole's floor
    place(env, env.peg, [c[0], c[1], rest_z], yaw=-np.pi / 2)
    t, d, cos = env.alignment()
    assert abs(t) < 1e-6 and d == pytest.approx(P.HOLE_HALF - P.SHAFT_HALF[2]) and cos > 0.999
    assert env._check_success() and env.reward() == pytest.approx(SCALE)
    settle(env)
    assert env._check_success(), "a peg resting in the hole stays inserted"


def test_peg_half_in_fails(peg):
    env = peg
    c, entrance = env.hole_pos, env.maple_points()["hole_entrance"]
    rest_z = c[2] - P.HOLE_HALF + P.SHAFT_HALF[2]
    # the shaft centre at the entrance: half of it (7.5 cm) inside
    place(env, env.peg, [entrance[0], entrance[1], rest_z], yaw=-np.pi / 2)
    t, d, cos = env.alignment()
    assert t == pytest.approx(P.HOLE_HALF_LENGTH) and cos > 0.999
    assert not env._check_success()
    r = env.reward()
    assert 0.0 < r < 0.1 * SCALE + 1e-9  # not grasped: reaching term only
    # 3 cm deeper is inside the success band
    place(env, env.peg, [entrance[0], entrance[1] - 0.035, rest_z], yaw=-np.pi / 2)
    assert env._check_success()


def test_peg_misaligned_30_degrees_fails(peg):
    env = peg
    c = env.hole_pos
    place(env, env.peg, c, yaw=-np.pi / 2 + np.radians(30))
    t, d, cos = env.alignment()
    assert abs(t) < 1e-6 and d < 1e-6
    assert cos == pytest.approx(np.cos(np.radians(30)), abs=1e-6)
    assert not env._check_success() and env.reward() < 0.1 * SCALE + 1e-9
    # the same place, off axis by 6 cm: also not inserted
    place(env, env.peg, c + [0.06, 0.0, 0.0], yaw=-np.pi / 2)
    assert not env._check_success()


# ----- the shipped plans solve the tasks (20-episode figures: bench/plans_custom.py) -----
@pytest.fixture(scope="module")
def plan_envs():
    from maple_cli.envs import build_env
    from maple_cli.spec.loader import load_spec

    envs = {
        name: build_env(load_spec(f"specs/{name}.yaml")) for name in ("cleanup", "peg_insertion")
    }
    yield envs
    for env in envs.values():
        env.close()


def test_cleanup_plan_succeeds(plan_envs):
    from maple_cli.plans import load_plan, run_episode

    env = plan_envs["cleanup"]
    result = run_episode(env, load_plan("specs/plans/cleanup.yaml", env), seed=3, keep_calls=True)
    assert result.success and result.success_final, result.summary()
    assert env.env.spam_in_bin() and env.env.jello_to_corner() < C.JELLO_SUCCESS_DIST
    assert {"push", "grasp", "reach", "release"} <= set(result.sketch)
    assert result.calls[-1]["task_reward"] > 0.8 * SCALE
    assert result.atomic_steps <= env.horizon


def test_peg_plan_succeeds_through_the_reward_stages(plan_envs):
    from maple_cli.plans import load_plan, run_episode

    env = plan_envs["peg_insertion"]
    result = run_episode(
        env, load_plan("specs/plans/peg_insertion.yaml", env), seed=5, keep_calls=True
    )
    assert result.success and result.success_final, result.summary()
    t, d, cos = env.env.alignment()
    assert d < P.SUCCESS_D and abs(t) <= P.SUCCESS_T and cos > P.SUCCESS_COS
    names = [c["primitive"] for c in result.calls]
    assert names.count("grasp") == 1 and "reach" in names and names[-1] == "atomic"
    g = names.index("grasp")
    assert result.calls[g - 1]["task_reward"] < 0.1 * SCALE + 1e-9  # reaching only
    assert result.calls[g]["task_reward"] >= 0.15 * SCALE  # the handle is held
    r = names.index("reach")
    assert result.calls[r]["task_reward"] > result.calls[g]["task_reward"]  # aligned better
    assert result.calls[-1]["task_reward"] == pytest.approx(SCALE)  # inserted


def test_pamdp_reset_by_seed_is_reproducible(plan_envs):
    """Through the PAMDP env (which reseeds robosuite's rng in place), as training does."""
    for env in plan_envs.values():
        a = env.reset(seed=42)
        env.step(env.names.index("atomic"), np.ones(env.max_param_dim))
        b = env.reset(seed=42)
        c = env.reset(seed=43)
        np.testing.assert_array_equal(a, b)
        assert np.abs(a - c).max() > 1e-3
