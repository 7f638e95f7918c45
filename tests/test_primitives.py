"""Each primitive on real robosuite Lift: targets reached within tolerance, step caps kept,
the yaw mapping, parameter truncation, and the absolute-goal controller path."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from maple_cli.control import wrap_angle, yaw_of_quat
from maple_cli.envs import build_env
from maple_cli.primitives.interpreter import bind
from maple_cli.spec.loader import load_library, load_primitive, load_spec

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def env():
    spec = load_spec(ROOT / "specs/lift.yaml")
    library = [*load_library(spec), load_primitive(ROOT / "primitives/reach_osc.yaml")]
    e = build_env(spec, library=library)
    yield e
    e.close()


def lift_with(*dirs: str):
    """Lift whose library takes each primitive from the first of `dirs` that has it."""
    folders = ",".join(str(ROOT / d) for d in dirs)
    return build_env(load_spec(ROOT / "specs/lift.yaml", overrides=[f"library.dirs=[{folders}]"]))


@pytest.fixture(scope="module")
def cross_env():
    """Lift with primitives/lift_cross's grasp and push (path lift_cross)."""
    e = lift_with("primitives/lift_cross")
    yield e
    e.close()


@pytest.fixture(scope="module")
def original_env():
    """Lift with the original's grasp (primitives/original) and push (lift_cross)."""
    e = lift_with("primitives/original", "primitives/lift_cross")
    yield e
    e.close()


def unit(env, bounds: str, world) -> np.ndarray:
    box = env.spec.workspace.bounds[bounds]
    lo, hi = np.asarray(box.low), np.asarray(box.high)
    return 2.0 * (np.asarray(world) - lo) / (hi - lo) - 1.0


def unit_yaw(env, yaw: float) -> float:
    lo, hi = env.spec.workspace.yaw_range
    return 2.0 * (yaw - lo) / (hi - lo) - 1.0


def call(env, name: str, params) -> dict:
    p = np.zeros(env.max_param_dim)
    p[: len(params)] = params
    return env.step(env.names.index(name), p)[3]


@pytest.mark.parametrize("name", ["reach", "reach_osc"])
def test_reach_gets_within_tolerance_and_cap(env, name) -> None:
    env.reset(0)
    target = np.array([-0.02, 0.08, 0.90])
    info = call(env, name, unit(env, "reach", target))
    assert info["primitive_success"]
    assert 1 <= info["atomic_steps"] <= 15
    assert np.linalg.norm(np.array(info["eef"][-1][:3]) - target) < 0.02
    np.testing.assert_allclose(info["params_world"]["pos"], target, atol=1e-9)


def test_reach_lifts_before_crossing(env) -> None:
    env.reset(0)
    target = np.array([-0.25, 0.15, 0.82])
    info = call(env, "reach", unit(env, "reach", target))
    z = np.array(info["eef"])[:, 2]
    xy = np.linalg.norm(np.array(info["eef"])[:, :2] - target[:2], axis=1)
    far = xy > 0.05  # while still far in xy, the hand stays near the lift height
    assert np.all(z[far] > env.spec.workspace.lift_height - 0.05)


def test_step_cap_is_kept_when_the_goal_is_out_of_reach(env) -> None:
    env.reset(0)
    info = call(env, "reach", unit(env, "reach", [-0.30, 0.30, 0.80]))
    assert info["atomic_steps"] == 15 and not info["primitive_success"]


def test_push_reaches_the_push_target(env) -> None:
    env.reset(0)
    src = np.array([-0.05, -0.05, 0.85])
    delta = np.array([0.4, 0.4, 0.0])  # x 0.25 m per unit: 0.1 m
    info = call(env, "push", [*unit(env, "push", src), 0.0, *delta])
    assert info["atomic_steps"] <= 20
    end = np.array(info["eef"][-1][:3])
    assert info["primitive_success"]
    assert np.linalg.norm(end - (src + [0.1, 0.1, 0.0])) < 0.02
    # push keypoints are [] on Lift: full penalty
    assert info["affordance"] == 0.0


def test_release_opens_in_exactly_four_steps(env) -> None:
    env.reset(0)
    call(env, "atomic", [0, 0, 0, 0, 1])  # start closing
    info = call(env, "release", [])
    assert info["atomic_steps"] == 4 and info["primitive_success"]
    fingers = env.env.sim.data.qpos[7:9]
    assert fingers[0] > 0.03 and fingers[1] < -0.03


def test_atomic_is_one_step_of_005_m_per_unit(env) -> None:
    env.reset(0)
    start = env.ctrl.pos()
    info = call(env, "atomic", [0, 0, 1.0, 0, 0])
    assert info["atomic_steps"] == 1
    dz = info["eef"][-1][2] - start[2]
    assert 0.01 < dz <= 0.05 + 1e-3


def test_yaw_mapping_and_grasp_turns_to_it(env) -> None:
    lo, hi = env.spec.workspace.yaw_range
    grasp = env.library[env.names.index("grasp")]
    for u, want in ((-1.0, lo), (0.0, 0.5 * (lo + hi)), (1.0, hi), (5.0, hi)):
        v = bind(grasp, np.array([0, 0, 0, u]), env.spec.workspace, env.atomic_dim)
        assert v["yaw"][0] == pytest.approx(want)
    env.reset(0)
    info = call(env, "grasp", [*unit(env, "grasp", [-0.1, 0.1, 0.85]), 0.5])
    want = lo + (hi - lo) * 0.75
    assert abs(env.ctrl.yaw() - want) < 0.2
    assert info["atomic_steps"] <= 20


def test_lift_cross_crosses_while_it_turns(env, cross_env) -> None:
    """A grasp that turns 1.4 rad and crosses 0.2 m: lift_hover holds its xy until the yaw
    is reached (the turn drifts it some), lift_cross moves across while turning; both go
    down only at the yaw, and lift_cross gets to the point in fewer steps (lift_hover: not
    within the cap). The logged quaternions read as the controller's yaw."""
    target = np.array([-0.25, 0.15, 0.83])
    yaw = env.spec.workspace.yaw_range[1] - 0.05
    u = [*unit(env, "grasp", target), unit_yaw(env, yaw)]
    runs = {}
    for name, e in (("hover", env), ("cross", cross_env)):
        e.reset(0)
        info = call(e, "grasp", u)
        assert yaw_of_quat(e.ctrl.quat_xyzw()) == pytest.approx(e.ctrl.yaw(), abs=1e-9)
        path = np.array(info["eef"])
        err = np.array([abs(wrap_angle(yaw - yaw_of_quat(q))) for q in path[:, 3:7]])
        turning = err > 0.2
        assert turning[:5].all() and not turning[-1]
        lift = e.spec.workspace.lift_height
        assert np.all(path[turning, 2] > lift - 0.05)  # no descent before the yaw
        left = np.linalg.norm(path[turning][-1, :2] - target[:2])  # xy left at the yaw
        near = np.linalg.norm(path[:, :3] - target, axis=1) < 0.02
        runs[name] = left, int(np.argmax(near)) if near.any() else len(path) + 1
    assert runs["cross"][0] < 0.05 < 0.1 < runs["hover"][0], runs
    assert runs["cross"][1] < runs["hover"][1], runs


def test_the_originals_grasp_closes_from_the_reach(cross_env, original_env) -> None:
    """The original's grasp closes the gripper from the step the point is reached (its
    REACHED state), lift_cross's grasp only after two more steps open: the same path and
    step count, but at the end the original's fingers have closed for 5 steps (shut: the
    gripper needs 4; the gap ~5 mm and closing) and lift_cross's for 3 (a ~32 mm gap, and a
    held gripper keeps that command: ~22 mm is as far as it ever closes)."""
    target = np.array([-0.1, 0.1, 0.90])  # in the air: nothing stops the fingers
    ends = {}
    for name, e in (("cross", cross_env), ("original", original_env)):
        e.reset(0)
        info = call(e, "grasp", [*unit(e, "grasp", target), unit_yaw(e, e.ctrl.yaw())])
        assert info["primitive_success"]
        ends[name] = info["atomic_steps"], float(np.abs(e.env.sim.data.qpos[7:9]).sum())
    assert ends["cross"][0] == ends["original"][0]
    assert ends["original"][1] < 0.01 < 0.02 < ends["cross"][1], ends


def test_padded_parameters_are_truncated(env) -> None:
    reach = env.library[env.names.index("reach")]
    a = bind(reach, np.array([0.1, 0.2, 0.3]), env.spec.workspace, env.atomic_dim)
    env.reset(0)
    info = env.step(env.names.index("reach"), np.array([0.1, 0.2, 0.3, 9, 9, 9, 9]))[3]
    np.testing.assert_allclose(info["params_world"]["pos"], a["pos"])


def test_absolute_goals_are_clipped_to_the_position_limits(env) -> None:
    env.reset(0)
    act = env.ctrl.goal_to_env(np.array([5.0, -5.0, 0.0]), -1.57, 1.0)
    lim = env.spec.workspace.position_limits
    np.testing.assert_allclose(act[:3], [lim.high[0], lim.low[1], lim.low[2]])
    assert act[6] == 1.0
    assert env.ctrl.goal_to_env(np.zeros(3), None, 0.05)[6] == 0.0  # dead band: hold
