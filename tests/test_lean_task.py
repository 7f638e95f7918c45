"""The lean loop's task code (maple_cli.envs.lean_task, MapleWipe's marker test) against
robosuite's own methods: the same contact answers on every step of plan episodes, the same
active markers and wipe information on every step of a Wipe plan, and on markers placed on
the test's boundaries to the last bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from robosuite.environments.manipulation.wipe import Wipe
from robosuite.utils import sim_utils

from maple_cli.envs import build_env
from maple_cli.plans import load_plan, run_episode
from maple_cli.spec.loader import load_spec

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wipe():
    env = build_env(load_spec(ROOT / "specs/wipe.yaml"))
    assert env.env.lean_task_code  # else both sides below would be robosuite's code
    yield env
    env.close()


@pytest.mark.parametrize("task", ["nut_assembly", "cleanup", "stack"])
def test_check_contact_agrees_with_robosuites_at_every_step(task) -> None:
    """Grasp-style groups (each fingerpad against the objects), a model against anything,
    single names and names the model lacks: the lean answer is robosuite's on every atomic
    step of the task's scripted plan, and both answers occur."""
    env = build_env(load_spec(ROOT / f"specs/{task}.yaml"))
    t = env.env
    grip = t.robots[0].gripper["right"]
    objects = [g for m in t.model.mujoco_objects for g in m.contact_geoms]
    queries = [
        (grip.important_geoms["left_fingerpad"], objects),
        (grip.important_geoms["right_fingerpad"], objects),
        (t.robots[0].robot_model, None),
        (grip, None),
        (objects[0], None),
        (["no_such_geom", *objects], grip.important_geoms["left_fingerpad"]),  # flipped
    ]
    seen: list[set] = [set() for _ in queries]

    def check() -> None:
        for (g1, g2), answers in zip(queries, seen, strict=True):
            theirs = sim_utils.check_contact(t.sim, g1, g2)
            assert t.check_contact(g1, g2) == theirs
            answers.add(theirs)

    assert t.lean_task_code
    try:
        with env.watching(check):
            run_episode(env, load_plan(ROOT / f"specs/plans/{task}.yaml", env), seed=0)
    finally:
        env.close()
    # every two-group query (fingerpads, and the flipped order of the last) met both answers
    for i in (0, 1, 5):
        assert seen[i] == {True, False}, (task, i)


def corners(task) -> list[str]:
    return task.robots[0].gripper["right"].important_geoms["corners"]


def both(task):
    """(lean, robosuite's) active markers and wipe information in the current state."""
    c = corners(task)
    lean = (task._get_active_markers(c), task._get_wipe_information())
    theirs = (Wipe._get_active_markers(task, c), Wipe._get_wipe_information(task))
    return lean, theirs


def assert_same(lean, theirs) -> None:
    (act_a, info_a), (act_b, info_b) = lean, theirs
    assert [id(m) for m in act_a] == [id(m) for m in act_b]
    assert info_a[0] == info_b[0]
    np.testing.assert_array_equal(info_a[1], info_b[1])
    np.testing.assert_array_equal(info_a[2], info_b[2])


def test_the_lean_loop_switches_the_lean_code_on_and_robosuites_loop_off() -> None:
    for loop, on in (("fast", True), ("robosuite", False)):
        spec = load_spec(ROOT / "specs/wipe.yaml", overrides=[f"task.control_loop={loop}"])
        env = build_env(spec)
        try:
            assert env.env.lean_task_code is on
        finally:
            env.close()


def test_plan_episode_agrees_at_every_step(wipe) -> None:
    """The scripted plan wipes most of the table: every atomic step's active set (often
    dozens of markers, often none) and wipe information match robosuite's exactly."""
    task = wipe.env
    seen = {"steps": 0, "active": 0}

    def check() -> None:
        lean, theirs = both(task)
        assert_same(lean, theirs)
        seen["steps"] += 1
        seen["active"] += len(lean[0])

    plan = load_plan(ROOT / "specs/plans/wipe.yaml", wipe)
    with wipe.watching(check):
        res = run_episode(wipe, plan, seed=0)
    assert res.task_reward > 0 and seen["steps"] == res.atomic_steps
    assert seen["active"] > 20  # the wiper really was over markers


@pytest.mark.parametrize("offset", [0.0, 0.02, 1e-15, 0.02 - 1e-15, 0.02 + 1e-15, -1e-15])
def test_markers_on_the_boundaries_are_decided_as_robosuite_decides(wipe, offset) -> None:
    """Markers moved onto the plane's boundaries (distance 0 and 2 cm, give or take one
    rounding) and onto the wiper's edges: the pruning's margin leaves each to robosuite's
    own arithmetic, so the decisions are the same."""
    task = wipe.env
    wipe.reset(3)
    data, model = task.sim.data, task.sim.model
    c = [np.array(data.geom_xpos[model.geom_name2id(g)]) for g in corners(task)]
    v1 = (c[0] - c[1]) / np.linalg.norm(c[0] - c[1])
    v2 = (c[3] - c[1]) / np.linalg.norm(c[3] - c[1])
    n = np.cross(v1, v2)
    n /= np.linalg.norm(n)
    rng = np.random.default_rng(int(offset * 1e17) % 2**32)
    ids = task._maple_marker_ids
    # inside the wiper, on its edges, and just outside, at the chosen height
    a = rng.choice([0.0, 1.0, 0.5, 1e-12, 1 - 1e-12, -1e-12], size=len(ids))
    b = rng.uniform(-0.1, 1.1, size=len(ids))
    pos = c[1] + a[:, None] * (c[0] - c[1]) + b[:, None] * (c[3] - c[1]) + offset * n
    saved, ncon = np.array(data.body_xpos), data.ncon
    data.ncon = max(1, ncon)  # robosuite's test only runs with contacts
    try:
        data.body_xpos[ids] = pos
        lean, theirs = both(task)
        assert_same(lean, theirs)
        assert 0 < len(theirs[0]) < len(ids) or offset <= 0 or offset > 0.02
    finally:
        data.body_xpos[:] = saved
        data.ncon = ncon
