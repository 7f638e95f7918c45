"""kill -9 in the middle of a real Lift run, then `maple run --resume` finishes it."""

from __future__ import annotations

import json
from pathlib import Path

from kill9 import kill_after_first_checkpoint
from typer.testing import CliRunner

from maple_cli import run_folder as rf
from maple_cli.cli import app

ROOT = Path(__file__).resolve().parents[1]
ARGS = [
    "run", "specs/lift.yaml", "--budget", "smoke", "--no-progress",
    "--set", "task.horizon=60",
    "--set", "train.epochs=4",
    "--set", "train.warmup_steps=60",
    "--set", "train.expl_steps_per_epoch=60",
    "--set", "train.train_steps_per_epoch=5",
    "--set", "eval.every=2",
    "--set", "agent.batch_size=32",
    "--set", "agent.hidden_sizes=[64, 64]",
]  # fmt: skip


def maple(*extra: str, runs: Path):
    """The CLI in this process (the kill needs a child; the rest need not pay its start-up)."""
    return CliRunner().invoke(app, [*ARGS, "--runs-dir", str(runs), *extra])


def test_kill_9_then_resume_continues_from_the_checkpoint(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    folder = runs / "lift" / "maple" / "seed_0"
    kill_after_first_checkpoint([*ARGS, "--runs-dir", str(runs)], folder, timeout_s=90)

    killed = rf.load_checkpoint(folder)["counters"]
    info = json.loads((folder / "run.json").read_text())
    assert info["status"] == "running" and 1 <= killed["epoch"] < 4

    refused = maple(runs=runs)
    assert refused.exit_code == 2 and "--resume" in refused.stderr, refused.stderr

    done = maple("--resume", "--json", runs=runs)
    assert done.exit_code == 0, done.stderr
    final = json.loads(done.stdout)
    assert final["run_folder"] == str(folder) and final["status"] == "done"

    info = json.loads((folder / "run.json").read_text())
    assert info["status"] == "done" and info["epoch"] == 4
    counters = rf.load_checkpoint(folder)["counters"]
    # every epoch's gradient steps ran exactly once: none redone, none lost
    assert counters["grad_steps"] == 4 * 5 and counters["epoch"] == 4
    assert counters["atomic_steps"] >= killed["atomic_steps"] + (4 - killed["epoch"]) * 60
    rows = rf.MetricsFile(folder / "metrics.jsonl").rows()
    assert [r["epoch"] for r in rows] == [2, 4]
    assert final["atomic_steps"] == counters["atomic_steps"] == rows[-1]["atomic_steps"]
