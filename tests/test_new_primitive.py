"""A new primitive is data: a YAML file, a spec line and a plan, no Python changed."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from maple_cli.cli import app

ROOT = Path(__file__).resolve().parents[1]

PRIMITIVE = """\
name: lift_by
description: Raise the end effector straight up by a parameterised height, gripper held.
params:
  - {name: height, kind: delta, scale: [0.0, 0.0, 0.15]}
step_cap: 12
affordance: null
program:
  - {op: move_to, target: start, offset: height, path: direct, gripper: hold, tol: 0.015}
"""

SPEC = """\
extends: {lift}
name: lift_new_primitive
library:
  names: [atomic, reach, grasp, push, release, lift_by]
  dirs: [prims]
"""

PLAN = """\
steps:
  - primitive: grasp
    params: {{pos: "cube + [0, 0, -0.005]", yaw: "grip_yaw(cube_yaw, pi / 2)"}}
  - primitive: lift_by
    params: {{height: "[0, 0, {h}]"}}
"""


def test_new_primitive_end_to_end(tmp_path: Path) -> None:
    (tmp_path / "prims").mkdir()
    (tmp_path / "prims" / "lift_by.yaml").write_text(PRIMITIVE)
    spec = tmp_path / "lift_new.yaml"
    spec.write_text(SPEC.format(lift=ROOT / "specs" / "lift.yaml"))
    plan = tmp_path / "plan.yaml"
    plan.write_text(PLAN.format(h=0.12))  # 0.12 m of the 0.15 m scale: parameter 0.8
    r = CliRunner().invoke(app, ["rollout", str(spec), "--plan", str(plan), "-n", "1", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["episodes"][0]["sketch"] == ["grasp", "lift_by"]
    assert doc["success_rate"] == 1.0  # the cube was lifted by the new primitive

    plan.write_text(PLAN.format(h=0.0))  # a zero lift does not lift the cube
    r = CliRunner().invoke(app, ["rollout", str(spec), "--plan", str(plan), "-n", "1", "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["success_rate"] == 0.0
