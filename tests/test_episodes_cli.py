"""`maple episodes RUN`: the logged episodes of one run, filtered and as JSON, and clear
errors for a folder without logs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from maple_cli.cli import report as report_cli
from maple_cli.logging.mcap_log import EpisodeLogger


@pytest.fixture(scope="module")
def cli() -> typer.Typer:
    app = typer.Typer()
    report_cli.register(app)
    return app


def write_episodes(run: Path, epochs: int = 3) -> None:
    """Per epoch: two train episodes (reach, reach) and one eval (grasp, atomic x3, reach)."""
    log = EpisodeLogger(run / "episodes")
    t = 0.0
    for epoch in range(epochs):
        log.open_segment(epoch)
        plan = [("train", 2 * epoch, ["reach", "reach"]),
                ("train", 2 * epoch + 1, ["reach", "reach"]),
                ("eval", epoch, ["grasp", "atomic", "atomic", "atomic", "reach"])]  # fmt: skip
        for mode, ep, sketch in plan:
            for call, name in enumerate(sketch):
                t += 0.5
                info = {"primitive": name, "atomic_steps": 10, "eef": [[0.0] * 7] * 10}
                log.log_call(episode=ep, call=call, mode=mode, info=info, params=[0.0],
                             reward=-1.0, sim_time=t)  # fmt: skip
            summary = {"return": -float(len(sketch)), "task_reward": 2.5 * epoch,
                       "success": mode == "eval" and epoch > 0}  # fmt: skip
            log.log_episode(episode=ep, mode=mode, summary=summary, sim_time=t)
    log.close()


def test_lists_episodes(tmp_path: Path, cli: typer.Typer) -> None:
    run = tmp_path / "runs" / "lift" / "maple" / "seed_0"
    write_episodes(run)
    r = CliRunner().invoke(cli, ["episodes", str(run)])
    assert r.exit_code == 0, r.output
    assert "9 of 9 logged episodes" in r.stdout
    assert "atomic×3" in r.stdout and "reach×2" in r.stdout

    r = CliRunner().invoke(cli, ["episodes", str(run), "--eval", "--json"])
    doc = json.loads(r.stdout)
    eps = doc["episodes"]
    assert [e["episode"] for e in eps] == [0, 1, 2] and {e["mode"] for e in eps} == {"eval"}
    assert [e["success"] for e in eps] == [False, True, True]
    assert eps[2]["sketch"] == ["grasp", "atomic", "atomic", "atomic", "reach"]
    assert eps[2]["atomic_steps"] == 50 and eps[2]["task_reward"] == 5.0 and eps[2]["epoch"] == 2

    r = CliRunner().invoke(cli, ["episodes", str(run), "--last", "2", "--json"])
    eps = json.loads(r.stdout)["episodes"]
    assert [(e["mode"], e["episode"]) for e in eps] == [("train", 5), ("eval", 2)]


def test_damaged_segment_warns_and_lists_the_rest(tmp_path: Path, cli: typer.Typer) -> None:
    run = tmp_path / "run"
    write_episodes(run)
    seg = run / "episodes" / "segment_00002.mcap"
    seg.write_bytes(seg.read_bytes()[:200])  # as if killed early in epoch 2
    r = CliRunner().invoke(cli, ["episodes", str(run), "--json"])
    assert r.exit_code == 0, r.output
    assert len(json.loads(r.stdout)["episodes"]) == 6
    assert "warning: segment_00002.mcap" in r.stderr and "not closed" in r.stderr


def test_bad_input(tmp_path: Path, cli: typer.Typer) -> None:
    r = CliRunner().invoke(cli, ["episodes", str(tmp_path / "nope")])
    assert r.exit_code == 2 and "no such folder" in r.stderr
    r = CliRunner().invoke(cli, ["episodes", str(tmp_path)])
    assert r.exit_code == 2 and "no episode logs" in r.stderr
    assert "Traceback" not in r.output


def test_a_file_for_the_run_folder_says_so(tmp_path: Path, cli: typer.Typer) -> None:
    (tmp_path / "run").write_text("")
    r = CliRunner().invoke(cli, ["episodes", str(tmp_path / "run")])
    assert r.exit_code == 2 and "is a file, not a folder" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
