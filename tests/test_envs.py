"""The PAMDP environment on real robosuite tasks: construction, seeded resets, the call
contract of docs/contracts.md, the episode budget rule."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from toy_options import TwoGoals
from toy_pamdp import ToyPAMDP

from maple_cli.envs import build_env
from maple_cli.spec.loader import load_spec
from maple_cli.spec.schema import VideoSpec

ROOT = Path(__file__).resolve().parents[1]
INFO_KEYS = {
    "primitive",
    "params_world",
    "atomic_steps",
    "steps_used",
    "primitive_success",
    "affordance",
    "task_reward",
    "task_reward_sum",
    "task_success",
    "task_success_any",
    "discard",
    "eef",
    "objects",
}


def to_unit(low, high, value) -> np.ndarray:
    lo, hi = np.asarray(low), np.asarray(high)
    return 2.0 * (np.asarray(value) - lo) / (hi - lo) - 1.0


@pytest.fixture(scope="module")
def lift():
    env = build_env(load_spec(ROOT / "specs/lift.yaml"))
    yield env
    env.close()


def test_lift_api_and_dims(lift) -> None:
    assert lift.names == ["atomic", "reach", "grasp", "push", "release"]
    assert lift.param_dims == [5, 3, 4, 7, 0]
    assert lift.max_param_dim == 7
    obs = lift.reset(0)
    assert obs.dtype == np.float32 and obs.shape == (lift.obs_dim,)
    assert lift.horizon == 150


def test_lift_seeded_reset_is_reproducible(lift) -> None:
    a = lift.reset(3)
    cube_a = lift.points()["cube"]
    lift.step(0, np.array([0.3, -0.2, 0.1, 0.0, 1.0, 0, 0]))
    b = lift.reset(3)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(cube_a, lift.points()["cube"])
    c = lift.reset(4)
    assert not np.allclose(cube_a, lift.points()["cube"])
    assert not np.array_equal(a, c)


def test_watching_calls_the_hook_per_atomic_step_and_restores_the_previous(lift) -> None:
    """The hook sees every atomic step of the block's calls and none after it, and the
    hook set before the block is back afterwards, also when the block raises."""
    seen: list[int] = []
    outer = lift.on_atomic_step
    lift.reset(0)
    with lift.watching(lambda: seen.append(lift.atomic_step)):
        lift.step(0, np.zeros(lift.max_param_dim))
    assert seen == list(range(1, lift.steps_used + 1)) and seen
    lift.step(0, np.zeros(lift.max_param_dim))
    assert len(seen) < lift.steps_used
    with pytest.raises(RuntimeError), lift.watching(seen.clear):
        raise RuntimeError("a failing episode")
    assert lift.on_atomic_step is outer
    with lift.watching(seen.clear), lift.watching(None):
        lift.step(0, np.zeros(lift.max_param_dim))  # None: no hook in the inner block
    assert seen and lift.on_atomic_step is outer


@pytest.mark.parametrize("toy", [ToyPAMDP, TwoGoals])
def test_the_toy_environments_call_the_hook_per_atomic_step(toy: type) -> None:
    """The runner's test doubles keep the hook's contract too: one call per atomic step
    their calls report, and the hook gone after the block."""
    env = toy(0)
    env.reset(seed=0)
    seen: list[int] = []
    steps, done = 0, False
    with env.watching(lambda: seen.append(1)):
        while not done:
            _, _, done, info = env.step(0, np.zeros(env.max_param_dim))
            steps += info["atomic_steps"]
    assert len(seen) == steps > 0 and env.on_atomic_step is None


def test_lift_grasp_then_reach_lifts_the_cube(lift) -> None:
    ws = lift.spec.workspace
    lift.reset(1)
    cube = lift.points()["cube"]
    p = np.zeros(lift.max_param_dim)
    p[:3] = to_unit(ws.bounds["grasp"].low, ws.bounds["grasp"].high, cube - [0, 0, 0.01])
    yaw = -lift.yaws()["cube"]
    lo, hi = ws.yaw_range
    yaw = lo + (yaw - lo) % (np.pi / 2)  # a cube is symmetric under quarter turns
    p[3] = to_unit(lo, hi, yaw)
    _, reward, done, info = lift.step(2, p)
    assert set(info) == INFO_KEYS
    assert info["primitive"] == "grasp" and info["primitive_success"]
    assert info["affordance"] == pytest.approx(1.0)
    assert 1 <= info["atomic_steps"] <= 20 and not done and not info["discard"]
    assert len(info["eef"]) == info["atomic_steps"] and len(info["eef"][0]) == 7
    assert len(info["objects"]["cube"]) == info["atomic_steps"]
    q = np.zeros(lift.max_param_dim)
    q[:3] = to_unit(ws.bounds["reach"].low, ws.bounds["reach"].high, cube + [0, 0, 0.12])
    _, reward, _, info = lift.step(1, q)
    assert info["task_success"] and info["task_success_any"]
    assert lift.points()["cube"][2] > 0.84
    # reach keypoint is the table centre + 0.10 m; the lifted cube is near it
    assert reward == pytest.approx(info["task_reward"] - 15.0 * (1 - info["affordance"]))


def test_push_group_with_empty_keypoints_scores_zero(lift) -> None:
    lift.reset(0)
    _, reward, _, info = lift.step(3, np.zeros(lift.max_param_dim))
    assert info["affordance"] == 0.0
    assert reward == pytest.approx(info["task_reward"] - 15.0)


def test_a_call_that_overruns_the_budget_is_discarded_and_ends_the_episode(lift) -> None:
    lift.reset(2)
    hold = np.zeros(lift.max_param_dim)
    for _ in range(lift.horizon - 2):
        _, _, done, info = lift.step(0, hold)
        assert not done and not info["discard"]
    assert info["steps_used"] == lift.horizon - 2
    far = np.array([1.0, 1.0, 1.0, 0, 0, 0, 0])
    _, _, done, info = lift.step(1, far)  # a long reach: executed in full
    assert info["atomic_steps"] > 2 and done and info["discard"]
    assert info["steps_used"] == lift.horizon - 2 + info["atomic_steps"]


def test_episode_budget_rule(lift) -> None:
    """Calls run to the horizon; the one that passes it is executed, discarded, and ends it."""
    lift.reset(0)
    far = np.array([1.0, 1.0, 1.0, 0, 0, 0, 0])  # reach the far corner: long calls
    used, calls, last = 0, 0, None
    while True:
        index = 1 if calls % 2 == 0 else 2
        p = far if calls % 4 < 2 else -far
        _, _, done, info = lift.step(index, p)
        calls += 1
        assert info["steps_used"] == used + info["atomic_steps"]
        used = info["steps_used"]
        last = info
        if done:
            break
        assert not info["discard"] and used < lift.horizon
    assert last["discard"] == (used > lift.horizon)
    assert used >= lift.horizon
    with pytest.raises(RuntimeError):
        lift.step(0, np.zeros(lift.max_param_dim))


TASKS = ["lift", "stack", "door", "pick_place_can", "nut_assembly", "wipe"]


def cameras(env) -> set[str]:
    model = env.env.sim.model
    return {model.camera_id2name(i) for i in range(model.ncam)}


@pytest.mark.parametrize("task", TASKS)
def test_task_constructs_resets_by_seed_and_steps(task: str) -> None:
    env = build_env(load_spec(ROOT / f"specs/{task}.yaml"))
    try:
        a = env.reset(7)
        pts = {k: v.copy() for k, v in env.points().items()}
        assert set(pts) >= set(env.env.point_names) - {"unwiped_nearest"}
        _, _, _, info = env.step(0, np.full(env.max_param_dim, 0.5))
        assert set(info) == INFO_KEYS and info["atomic_steps"] == 1
        b = env.reset(7)
        np.testing.assert_array_equal(a, b)
        for k, v in env.points().items():
            np.testing.assert_array_equal(v, pts[k])
        assert a.shape == (env.obs_dim,) and np.isfinite(a).all()
        assert env.max_param_dim == max(env.param_dims)
        assert not env.task_success()
        assert VideoSpec().camera in cameras(env)  # the videos' default camera
    finally:
        env.close()


@pytest.mark.parametrize("task", ["cleanup", "peg_insertion"])
def test_our_own_tasks_have_the_videos_default_camera(task: str) -> None:
    env = build_env(load_spec(ROOT / f"specs/{task}.yaml"))
    try:
        assert VideoSpec().camera in cameras(env)
    finally:
        env.close()


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("affordances.groups.grasp.keypoints=[{object: cub}]", "'cub' is not a point of Lift"),
        ("task.env=NoSuchTask", "unknown task 'NoSuchTask'"),
        ("task.env=PickPlaceMilk", "task.env: 'PickPlaceMilk' has no maple_points()"),
        ("task.kwargs={nosuch_kwarg: 1}", "task.kwargs: Lift does not take it"),
        ("task.robot=Pandaa", "task.robot: robosuite has no robot 'Pandaa'"),
        ("task.observations=[robot0_eef_pos, nosuch_obs]", "'nosuch_obs' not produced by Lift"),
    ],
)
def test_bad_task_names_are_spec_errors(override: str, message: str) -> None:
    from maple_cli.spec import SpecError

    spec = load_spec(ROOT / "specs/lift.yaml", overrides=[override])
    with pytest.raises(SpecError, match=message):
        build_env(spec)


def test_stacks_release_bonus_pays_only_a_released_stack() -> None:
    """task.kwargs.release_bonus (the original code's Stack bonus, a labelled option) adds
    bonus x reward_scale / 2 to the steps where cubeA rests on cubeB released, and nothing
    elsewhere: the same plan episode, with and without it."""
    from maple_cli.plans import load_plan, run_episode

    runs = []
    for kwargs in ("{}", "{release_bonus: 2.0}"):
        env = build_env(load_spec(ROOT / "specs/stack.yaml", overrides=[f"task.kwargs={kwargs}"]))
        plan = load_plan(ROOT / "specs/plans/stack.yaml", env)
        runs.append(run_episode(env, plan, 1, keep_calls=True).calls)
        env.close()
    base, bonus = runs
    assert [c["task_success"] for c in base] == [c["task_success"] for c in bonus]
    assert any(c["task_success"] for c in base)
    for b, w in zip(base, bonus, strict=True):
        extra = 2.0 * 5.0 / 2 if b["task_success"] else 0.0
        assert w["task_reward"] == pytest.approx(b["task_reward"] + extra)


@pytest.mark.parametrize("value", ["abc", "-1", "true", "[2]"])
def test_a_bad_release_bonus_is_a_spec_error(value: str) -> None:
    from maple_cli.spec import SpecError

    spec = load_spec(ROOT / "specs/stack.yaml", overrides=[f"task.kwargs.release_bonus={value}"])
    with pytest.raises(SpecError, match="task.kwargs.release_bonus: .* is not a number in"):
        build_env(spec)


def test_a_task_of_your_own_is_imported_by_module(tmp_path: Path, monkeypatch) -> None:
    """task.module imports a user's task; it is then listed and built like a built-in one."""
    from maple_cli.envs.factory import known_tasks

    (tmp_path / "user_tasks_mod.py").write_text(
        "from maple_cli.envs.tasks import MapleLift\n\n\nclass UserLift(MapleLift):\n    pass\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = load_spec(
        ROOT / "specs/lift.yaml", overrides=["task.env=UserLift", "task.module=user_tasks_mod"]
    )
    env = build_env(spec)
    try:
        obs = env.reset(0)
        assert obs.shape == (env.obs_dim,) and "cube" in env.points()
    finally:
        env.close()
    paper = {"Lift", "Door", "PickPlaceCan", "Wipe", "Stack", "NutAssemblyRound"}
    known = set(known_tasks())
    assert paper | {"Cleanup", "PegInsertion", "UserLift"} <= known
    assert not any(name.startswith("Maple") for name in known)


def test_a_task_of_your_own_must_take_robosuites_arguments(tmp_path: Path, monkeypatch) -> None:
    from maple_cli.spec import SpecError

    (tmp_path / "narrow_tasks_mod.py").write_text(
        "from maple_cli.envs.tasks import MapleLift\n\n\n"
        "class NarrowLift(MapleLift):\n"
        "    def __init__(self, robots, controller_configs=None):\n"
        "        super().__init__(robots=robots, controller_configs=controller_configs)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = load_spec(
        ROOT / "specs/lift.yaml", overrides=["task.env=NarrowLift", "task.module=narrow_tasks_mod"]
    )
    with pytest.raises(SpecError, match=r"task\.env: NarrowLift does not take '\w+', an argument"):
        build_env(spec)


def test_a_task_module_that_does_not_import_is_a_spec_error() -> None:
    from maple_cli.spec import SpecError

    spec = load_spec(ROOT / "specs/lift.yaml", overrides=["task.module=no_such_mod_xyz"])
    with pytest.raises(SpecError, match=r"task.module: cannot import 'no_such_mod_xyz'"):
        build_env(spec)


def test_a_primitive_naming_a_missing_box_is_a_spec_error(tmp_path: Path) -> None:
    from maple_cli.spec import SpecError

    text = (
        (ROOT / "primitives" / "reach.yaml").read_text().replace("bounds: reach", "bounds: nobox")
    )
    (tmp_path / "reach.yaml").write_text(text)
    spec = load_spec(ROOT / "specs/lift.yaml", overrides=[f"library.dirs=[{tmp_path}]"])
    with pytest.raises(SpecError, match=r"reach\.yaml: primitive 'reach'.*'nobox'"):
        build_env(spec)
