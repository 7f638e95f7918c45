"""Plans: the shipped plans solve their tasks (a few seeded episodes each; the 20-episode
figures are bench/plans.py's), and bad plans exit 2 naming the file and line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from maple_cli.envs import build_env
from maple_cli.plans import PlanError, load_plan, run_plan, summarize
from maple_cli.spec.loader import load_spec

ROOT = Path(__file__).resolve().parents[1]


def maple(*args: str):
    """The CLI in-process (a subprocess costs seconds of imports per call)."""
    from typer.testing import CliRunner

    from maple_cli.cli import app

    return CliRunner().invoke(app, list(args), catch_exceptions=False)


def test_rollout_cli_subprocess_json() -> None:
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "maple_cli",
            "rollout",
            "specs/lift.yaml",
            "--plan",
            "specs/plans/lift.yaml",
            "-n",
            "1",
            "--json",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["success_rate"] == 1.0
    assert doc["episodes"][0]["sketch"] == ["grasp", "reach"]


@pytest.mark.parametrize(
    ("task", "episodes"),
    [
        ("lift", 2),
        ("stack", 1),
        ("pick_place_can", 1),
        ("nut_assembly", 1),
        ("door", 1),
        ("wipe", 1),
    ],
)
def test_plan_succeeds(task: str, episodes: int) -> None:
    env = build_env(load_spec(ROOT / f"specs/{task}.yaml"))
    plan = load_plan(ROOT / f"specs/plans/{task}.yaml", env)
    out = summarize(run_plan(env, plan, episodes, seed=1))
    env.close()
    assert out["success_rate"] >= 0.5, out
    if task == "wipe":
        assert out["wiped_fraction_mean"] >= 0.6
    for ep in out["episodes"]:
        assert (
            ep["sketch"]
            == [s.primitive for s in plan.steps for _ in range(s.repeat)][: len(ep["sketch"])]
        )
        assert 0 < ep["atomic_steps"] <= 150


BAD = {
    "unknown primitive": ("- primitive: pick\n  params: {}\n", 3, "'pick' is not in"),
    "unknown object": (
        "- primitive: reach\n  params: {pos: 'mug + [0, 0, 0.1]'}\n",
        4,
        "unknown name(s) mug",
    ),
    "wrong length": ("- primitive: reach\n  params: {pos: '[0.1, 0.2]'}\n", 4, "takes 3"),
    "unknown parameter": ("- primitive: release\n  params: {force: 1}\n", 4, "no parameter"),
    "private attribute": (
        "- primitive: reach\n  params: {pos: 'cube.__class__'}\n",
        4,
        "attribute access is not allowed",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_plan_exits_2_with_file_and_line(tmp_path: Path, case: str) -> None:
    body, line, message = BAD[case]
    plan = tmp_path / "bad.yaml"
    plan.write_text("description: broken\nsteps:\n" + body)
    r = maple("rollout", "specs/lift.yaml", "--plan", str(plan), "-n", "1")
    assert r.exit_code == 2, r.output
    assert f"{plan}:{line}:" in r.output and message in r.output


def test_plan_errors_are_collected(tmp_path: Path) -> None:
    env = build_env(load_spec(ROOT / "specs/lift.yaml"))
    plan = tmp_path / "two.yaml"
    plan.write_text("steps:\n  - primitive: nope\n  - primitive: reach\n    params: {pos: 'mug'}\n")
    with pytest.raises(PlanError) as exc:
        load_plan(plan, env)
    env.close()
    assert len(exc.value.errors) == 2


def test_pick_place_bread_transfer_task() -> None:
    """The transfer target (issue #15): PickPlaceCan's bins with the loaf, its own points,
    and its plan solving seeded episodes (60% over seeds 1-20; seeds 2-3 are solved)."""
    spec = load_spec(ROOT / "specs/transfer/pick_place_bread.yaml")
    assert spec.task.env == "PickPlaceBread" and spec.name == "pick_place_bread"
    assert spec.affordances.groups["grasp"].keypoints[0].object == "bread"
    env = build_env(spec)
    points = env.env.maple_points()
    assert set(points) == {"bread", "bin2", "bread_target"}
    assert points["bread"][1] < 0 < points["bread_target"][1]  # from bin 1 to bin 2
    plan = load_plan(ROOT / "specs/transfer/plans/pick_place_bread.yaml", env)
    out = summarize(run_plan(env, plan, 2, seed=2))
    env.close()
    assert out["success_rate"] == 1.0, out
