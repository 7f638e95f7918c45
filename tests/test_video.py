"""Evaluation videos on real Lift: `logging.video` films the chosen evaluations into videos/,
one labelled frame per atomic step, and `maple episodes RUN --video N` films a logged
episode again from its seed and calls, frame for frame the same episode."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_episodes_cli import write_episodes
from typer.testing import CliRunner

from maple_cli.cli import app
from maple_cli.logging.readers import read_episodes
from maple_cli.logging.video import label_frame, read_frames

ROOT = Path(__file__).resolve().parents[1]


def maple(*args: str):
    return CliRunner().invoke(app, list(args))


@pytest.fixture(scope="module")
def filmed_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two epochs of real Lift with every evaluation filmed (20-step episodes)."""
    runs = tmp_path_factory.mktemp("runs")
    r = maple(
        "run", "specs/lift.yaml", "--budget", "smoke", "--runs-dir", str(runs), "--no-progress",
        "--set", "logging.video.evaluations=all", "--set", "task.horizon=20",
        "--set", "train.epochs=2", "--set", "eval.every=1",
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    return runs / "lift" / "maple" / "seed_0"


def eval_episodes(run: Path) -> list[tuple[int, dict]]:
    return [(i, e) for i, e in enumerate(read_episodes(run).episodes) if e["mode"] == "eval"]


def test_every_evaluation_is_filmed_one_frame_per_atomic_step(filmed_run: Path) -> None:
    videos = sorted(p.name for p in (filmed_run / "videos").iterdir())
    assert videos == ["epoch_0001_ep00.mp4", "final_ep00.mp4"]
    (_, first), (_, final) = eval_episodes(filmed_run)
    for name, ep in zip(videos, (first, final), strict=True):
        frames = read_frames(filmed_run / "videos" / name)
        assert len(frames) == ep["atomic_steps"] > 0
        assert frames[0].shape == (256, 256, 3)
    rows = [json.loads(line) for line in (filmed_run / "metrics.jsonl").read_text().splitlines()]
    assert all(row["video_s"] > 0 for row in rows)
    done = json.loads((filmed_run / "final.json").read_text())
    assert 0 < done["video_s"] < done["wall_s"]


def test_a_replayed_episode_is_the_logged_one(filmed_run: Path, tmp_path: Path) -> None:
    index, final = eval_episodes(filmed_run)[-1]
    out = tmp_path / "again.mp4"
    r = maple("episodes", str(filmed_run), "--video", str(index), "--out", str(out), "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["matches_log"] and doc["mismatches"] == [] and doc["seed"] == final["seed"]
    again, filmed = read_frames(out), read_frames(filmed_run / "videos" / "final_ep00.mp4")
    assert len(again) == len(filmed) == final["atomic_steps"]
    # the same states rendered and encoded the same way: the same pixels
    diff = [np.abs(a.astype(int) - b.astype(int)).max() for a, b in zip(again, filmed, strict=True)]
    assert max(diff) <= 2


def test_a_training_episode_replays_too(filmed_run: Path) -> None:
    episodes = read_episodes(filmed_run).episodes
    index = next(i for i, e in enumerate(episodes) if e["mode"] == "train" and e["calls"] > 1)
    r = maple("episodes", str(filmed_run), "--video", str(index), "--camera", "frontview")
    assert r.exit_code == 0, r.output
    assert "matches the log" in r.stdout
    assert (
        len(read_frames(filmed_run / "videos" / f"episode_{index}.mp4"))
        == (episodes[index]["atomic_steps"])
    )


def test_label_is_drawn_on_the_frame() -> None:
    frame = np.full((64, 128, 3), 90, dtype=np.uint8)
    out = label_frame(frame, "call 2: grasp", "step 7")
    assert out.shape == frame.shape
    band, below = out[:16], out[17:]  # a 10-pixel font (the smallest) on a 16-pixel band
    assert (band > 200).any() and (below == 90).all()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--video", "999"], "no logged episode #999"),
        (["--out", "x.mp4"], "give --video N too"),
        (["--video", "0", "--out", "x.avi"], "--out x.avi: give a file name ending in .mp4"),
        (["--camera", "frontview"], "--camera: give --video N too"),
        (["--video", "0", "--camera", "nose"], "--camera nose: not a camera of Lift"),
    ],
)
def test_bad_replay_requests(filmed_run: Path, args: list[str], message: str) -> None:
    r = maple("episodes", str(filmed_run), *args)
    assert r.exit_code == 2 and message in r.stderr, r.output
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.output


def test_an_episode_logged_without_its_seed_cannot_be_replayed(tmp_path: Path) -> None:
    write_episodes(tmp_path / "run", epochs=1)
    r = maple("episodes", str(tmp_path / "run"), "--video", "0")
    assert r.exit_code == 2 and "no logged seed" in r.stderr, r.output


def test_a_camera_the_task_lacks_is_a_spec_error_before_anything_is_written(
    tmp_path: Path,
) -> None:
    r = maple(
        "run", "specs/lift.yaml", "--budget", "smoke", "--runs-dir", str(tmp_path),
        "--set", "logging.video.evaluations=final", "--set", "logging.video.camera=nose",
    )  # fmt: skip
    assert r.exit_code == 2, r.output
    assert "logging.video.camera: 'nose' is not a camera of Lift" in r.stderr
    assert "agentview" in r.stderr and not any(tmp_path.iterdir())
