"""Plan demonstrations (beyond the paper, labelled): `maple run SPEC --demos PLAN` starts
the warm-up with scripted-plan episodes in the replay buffer, on real Lift."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
import yaml
from typer.testing import CliRunner

from maple_cli.cli import app
from maple_cli.logging.readers import read_episodes

ROOT = Path(__file__).resolve().parents[1]


def maple(*args: str):
    return CliRunner().invoke(app, list(args))


def test_demos_fill_the_start_of_the_warm_up(tmp_path: Path) -> None:
    r = maple("run", "specs/lift.yaml", "--budget", "smoke", "--demos", "specs/plans/lift.yaml",
              "--demo-episodes", "3", "--runs-dir", str(tmp_path), "--no-progress")  # fmt: skip
    assert r.exit_code == 0, r.output
    run = tmp_path / "lift" / "maple_demos" / "seed_0"
    spec = yaml.safe_load((run / "spec.yaml").read_text())
    assert spec["baseline"] == "maple_demos" and spec["train"]["demos"]["episodes"] == 3
    assert spec["train"]["demos"]["plan"] == str(ROOT / "specs/plans/lift.yaml")
    train = [e for e in read_episodes(run).episodes if e["mode"] == "train"]
    assert [e.get("demo", False) for e in train[:4]] == [True, True, True, False]
    # Lift's plan (grasp, reach) solves every seed: the demonstrations are successes
    assert all(e["success"] and e["sketch"] == ["grasp", "reach"] for e in train[:3])
    # and they are in the replay buffer: its first transitions are their calls
    state = torch.load(run / "checkpoints" / "latest.pt", weights_only=False)
    names = spec["library"]["names"]
    grasp, reach = names.index("grasp"), names.index("reach")
    assert state["buffer"]["action"][:6].tolist() == [grasp, reach] * 3


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--demos", "specs/plans/nope.yaml"], "--demos specs/plans/nope.yaml: no such file"),
        (["--demos", "specs/plans"], "is a folder"),
        (["--demo-episodes", "3"], "give --demos PLAN too"),
        (["--demos", "specs/plans/door.yaml"], "reach_osc"),  # Door's plan on Lift
        (["--set", "train.demos.episodes=3", "--set", "train.demos.plan=specs/plans/lift.yaml"],
         "labelled <baseline>_demos"),
        (["--set", "agent.sketch.primitives=[grasp]"], "labelled <baseline>_sketch"),
    ],
)  # fmt: skip
def test_bad_demos_are_one_line_errors(tmp_path: Path, args: list[str], message: str) -> None:
    runs = tmp_path / "runs"
    r = maple("run", "specs/lift.yaml", "--budget", "smoke", *args, "--runs-dir", str(runs),
              "--no-progress")  # fmt: skip
    assert r.exit_code == 2 and message in r.stderr, r.output
    assert "Traceback" not in r.output and not runs.exists()
