"""`maple rollout SPEC --plan PLAN`: run a scripted plan through the PAMDP env."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from maple_cli.cli.common import (
    BAD_INPUT,
    MAX_SEED,
    RUNTIME_ERROR,
    check_output_folder,
    emit_json,
    fail,
    load_checked,
    stdout,
)

MAX_EPISODES = 10_000
"""Most episodes one rollout runs (as `maple sweep` takes at most 10,000 seeds)."""


def rollout(
    spec: Path = typer.Argument(..., help="A task spec, e.g. specs/lift.yaml."),
    plan: Path = typer.Option(..., "--plan", "-p", help="A plan, e.g. specs/plans/lift.yaml."),
    episodes: int = typer.Option(
        5, "--episodes", "-n", min=1, max=MAX_EPISODES, help="Seeded episodes to run."
    ),
    seed: int = typer.Option(
        0, "--seed", "-s", min=0, max=MAX_SEED, help="Seed of the first episode."
    ),
    sets: list[str] = typer.Option([], "--set", help="Override: dotted.key=VALUE (repeatable)."),
    video: Path | None = typer.Option(None, "--video", help="Render the episodes to FILE.mp4."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON document."),
) -> None:
    """Run a plan for N seeded episodes: success rate, task reward, atomic steps, sketches."""
    from maple_cli.spec import SpecError
    from maple_cli.spec.loader import locate_errors, resolve_spec

    if seed + episodes - 1 > MAX_SEED:
        fail([f"--seed {seed} --episodes {episodes}: the last seed passes {MAX_SEED}"])
    if video is not None:
        problem = video_problem(video)
        if problem:
            fail([problem])
    try:
        resolved = load_checked(spec, overrides=sets)
    except SpecError as exc:
        fail(exc.errors)
    from maple_cli.envs import build_env
    from maple_cli.logging.video import Recorder, write_mp4
    from maple_cli.plans import PlanError, load_plan, run_episode, summarize

    try:
        env = build_env(resolved, render=video is not None)
    except SpecError as exc:
        fail(locate_errors(exc.errors, resolve_spec(spec, overrides=sets)))
    except (FileNotFoundError, ValueError) as exc:
        fail([f"{spec}: {exc}"])
    try:
        try:
            the_plan = load_plan(plan, env)
        except SpecError as exc:  # a PlanError or the YAML reader's own
            fail(exc.errors, BAD_INPUT)
        recorder = None
        if video is not None:  # logging.video's size and camera (--set logging.video.width=...)
            v = resolved.logging.video
            recorder = Recorder(env, width=v.width, height=v.height, camera=v.camera)
        try:
            with env.watching(recorder.grab if recorder is not None else None):
                results = [run_episode(env, the_plan, seed + i) for i in range(episodes)]
        except PlanError as exc:  # an expression that fails on the state of a later call
            fail(exc.errors, BAD_INPUT)
        except Exception as exc:  # noqa: BLE001 - a simulation failure is a runtime error
            fail([f"{plan}: the rollout failed: {type(exc).__name__}: {exc}"], RUNTIME_ERROR)
        if video is not None:
            write_mp4(video, recorder.frames, resolved.task.control_freq)
    finally:
        env.close()
    summary = {"spec": str(spec), "plan": str(plan), "seed": seed, **summarize(results)}
    if video is not None:
        summary["video"] = str(video)
    if as_json:
        emit_json(summary)
        return
    table = Table(title=f"{resolved.name}: {plan}")
    for col in ("seed", "success", "task reward", "atomic steps", "sketch"):
        table.add_column(col)
    for r in summary["episodes"]:
        table.add_row(
            str(r["seed"]),
            "yes" if r["success"] else "no",
            f"{r['task_reward']:.1f}",
            str(r["atomic_steps"]),
            " ".join(r["sketch"]),
        )
    stdout.print(table)
    line = (
        f"success {summary['success_rate']:.0%} over {len(results)} episodes, "
        f"mean task reward {summary['task_reward_mean']:.1f}, "
        f"mean atomic steps {summary['atomic_steps_mean']:.1f}"
    )
    if "wiped_fraction_mean" in summary:
        line += f", wiped {summary['wiped_fraction_mean']:.0%} of the markers"
    stdout.print(line)


def video_problem(video: Path) -> str | None:
    """Why --video FILE cannot be written, or None (checked before anything runs)."""
    if video.suffix.lower() != ".mp4":
        return f"--video {video}: give a file name ending in .mp4"
    if video.is_dir():
        return f"--video {video}: is a folder; give a file name ending in .mp4"
    return check_output_folder("--video", video, video.parent)


def register(app: typer.Typer) -> None:
    """Add this module's commands to the app."""
    app.command("rollout")(rollout)
