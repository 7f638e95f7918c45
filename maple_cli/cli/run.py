"""`maple run`: train one (task, baseline, seed) into runs/<spec>/<baseline>/seed_<n>/."""

from __future__ import annotations

import json
import shlex
import signal
import sys
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

from maple_cli.cli.common import (
    MAX_SEED,
    OK,
    RUNTIME_ERROR,
    emit_json,
    fail,
    load_checked,
    require_output_folder,
)

INTERRUPTED = 130
"""Exit code after a Ctrl-C that stopped the run at a checkpoint (128 + SIGINT)."""


class _Bar:
    """Rich progress bar on stderr: atomic steps, epoch, last eval success, updates/s, ETA.

    When stderr is not a terminal (nohup, a sweep's log file) it prints one plain line per
    epoch instead, so that a log shows how the run went.
    """

    def __init__(self, enabled: bool):
        self.progress: Progress | None = None
        self.lines = enabled and not sys.stderr.isatty()
        self._last_epoch = -1
        if not enabled or self.lines:
            return
        self.progress = Progress(
            TextColumn("[bold]{task.fields[phase]:<9}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("steps  epoch {task.fields[epoch]}"),
            TextColumn("success {task.fields[success]}"),
            TextColumn("{task.fields[ups]} upd/s"),
            TextColumn("ETA {task.fields[eta]}"),
            console=Console(stderr=True),
            transient=False,
        )
        self.task = self.progress.add_task(
            "run", total=None, phase="start", epoch="-", success="-", ups="-", eta="-"
        )

    def __enter__(self) -> _Bar:
        if self.progress is not None:
            self.progress.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.progress is not None:
            self.progress.stop()

    def __call__(self, p: dict[str, Any]) -> None:
        from maple_cli.runner import seconds_str

        success = p["last_success"]
        ups = p["updates_per_s"]
        if self.lines:
            if p["epoch"] != self._last_epoch or p["phase"] == "evaluated":
                self._last_epoch = p["epoch"]
                typer.echo(
                    f"{p['phase']} epoch {p['epoch']}/{p['epochs']} steps {p['atomic_steps']}"
                    f"/{p['total_steps']} success "
                    f"{'-' if success is None else f'{100 * success:.0f}%'} upd/s "
                    f"{'-' if ups is None else f'{ups:.1f}'} ETA {seconds_str(p['eta_s'])}",
                    err=True,
                )
            return
        if self.progress is None:
            return
        self.progress.update(
            self.task,
            completed=p["atomic_steps"],
            total=p["total_steps"],
            phase=p["phase"],
            epoch=f"{p['epoch']}/{p['epochs']}",
            success="-" if success is None else f"{100 * success:.0f}%",
            ups="-" if ups is None else f"{ups:.1f}",
            eta=seconds_str(p["eta_s"]),
        )


def run(
    spec_path: Path = typer.Argument(
        ..., metavar="SPEC", help="A task spec, e.g. specs/lift.yaml."
    ),
    baseline: str = typer.Option("maple", "--baseline", "-b", help="Baseline from baselines.yaml."),
    seed: int | None = typer.Option(
        None, "--seed", min=0, max=MAX_SEED, help="Overrides the spec's seed."
    ),
    budget: str = typer.Option(
        "quick", "--budget", help="smoke | quick | cpu | paper (budgets.yaml)."
    ),
    sets: list[str] = typer.Option([], "--set", help="Override: dotted.key=VALUE (repeatable)."),
    runs_dir: Path = typer.Option(Path("runs"), "--runs-dir", help="Root of the run folders."),
    resume: bool = typer.Option(False, "--resume", help="Continue from the last checkpoint."),
    as_json: bool = typer.Option(False, "--json", help="Print the final metrics as JSON."),
    threads: int = typer.Option(
        1, "--threads", min=1, help="Torch CPU threads (1 is fastest for these sizes)."
    ),
    progress: bool = typer.Option(
        True, "--progress/--no-progress", help="Show the progress bar on stderr."
    ),
    sketch: Path | None = typer.Option(
        None,
        "--sketch",
        metavar="FILE_OR_RUN",
        help="Train with a fixed task sketch (transfer): a finished run folder (the medoid of "
        "its solved final sketches) or a YAML/JSON file (a list of primitives, or `maple "
        "sketch --json`'s output). The run's baseline becomes <baseline>_sketch.",
    ),
    demos: Path | None = typer.Option(
        None,
        "--demos",
        metavar="PLAN",
        help="Beyond the paper: start the warm-up with --demo-episodes episodes of this "
        "scripted plan (e.g. specs/plans/lift.yaml). The run's baseline becomes <baseline>_demos.",
    ),
    demo_episodes: int | None = typer.Option(
        None, "--demo-episodes", min=1, max=10_000, help="With --demos: plan episodes (20)."
    ),
) -> None:
    """Train one (task, baseline, seed): warm-up, epochs of exploration and gradient steps,
    evaluations, checkpoints. Ctrl-C stops after a checkpoint; --resume continues."""
    from maple_cli import run_folder as rf
    from maple_cli.run_folder import RunFolderError, check_folder, read_run_file
    from maple_cli.runner import Runner, resume_diff, saved_spec
    from maple_cli.spec import SpecError
    from maple_cli.spec.loader import (
        DEMO_EPISODES,
        demo_overrides,
        demos_label,
        locate_errors,
        resolve_spec,
    )

    overrides = list(sets) + ([f"seed={seed}"] if seed is not None else [])
    label = baseline
    if sketch is not None:
        names = read_sketch(sketch)
        label += "_sketch"
        overrides.append(f"agent.sketch.primitives={json.dumps(names)}")
    if demo_episodes is not None and demos is None:
        fail(["--demo-episodes: give --demos PLAN too (the plan to demonstrate)"])
    if demos is not None:
        if not demos.is_file():
            what = "is a folder" if demos.is_dir() else "no such file"
            fail([f"--demos {demos}: {what}; give a plan file, e.g. specs/plans/lift.yaml"])
        label = demos_label(label)
        overrides += demo_overrides(demos, demo_episodes or DEMO_EPISODES)
    if label != baseline:
        overrides.append(f"baseline={label}")
    try:
        spec = load_checked(spec_path, baseline=baseline, budget=budget, overrides=overrides)
    except SpecError as exc:
        fail(exc.errors)
    folder = rf.run_folder(runs_dir, spec)
    require_output_folder("--runs-dir", runs_dir, folder)
    try:
        state = check_folder(folder, resume)
        if state != "fresh" and (folder / "spec.yaml").is_file():
            diffs = resume_diff(saved_spec(folder / "spec.yaml"), spec)
            if diffs:
                fail([f"{folder}: --resume with a different spec ({d})" for d in diffs])
        if (
            state == "done"
            and spec.train.epochs <= read_run_file(folder / "run.json", ("epoch",))["epoch"]
        ):
            typer.echo(f"{folder}: already finished; nothing to resume", err=True)
            if as_json:
                final = read_run_file(folder / "final.json")
                emit_json({"run_folder": str(folder), "status": "done", **final})
            raise typer.Exit(OK)
        runner = Runner(
            spec,
            folder,
            budget=budget,
            command=shlex.join(["maple", *sys.argv[1:]]),
            progress=_Bar(progress),
            threads=threads,
        )
    except RunFolderError as exc:
        fail([str(exc)])

    interrupts = 0

    def on_signal(signum: int, frame: Any) -> None:
        nonlocal interrupts
        interrupts += 1
        if interrupts > 1:
            raise KeyboardInterrupt
        typer.echo("\nstopping after a checkpoint (Ctrl-C again to abort)", err=True)
        runner.request_stop()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with runner.progress:
            final = runner.run(resume=state != "fresh")
    except KeyboardInterrupt:
        fail([f"{folder}: aborted without a checkpoint past the last one"], INTERRUPTED)
    except RunFolderError as exc:
        fail([str(exc)])
    except SpecError as exc:  # found while building the task; nothing was written
        fail(locate_errors(exc.errors, resolve_spec(spec_path, baseline, budget, overrides)))
    except Exception as exc:  # runtime failure: one line here, the traceback in error.log
        log = folder / "error.log"
        where = f" (traceback in {log})" if log.is_file() else ""
        fail([f"{type(exc).__name__}: {exc}{where}"], RUNTIME_ERROR)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if final is None:
        typer.echo(f"{folder}: stopped at a checkpoint; continue with --resume", err=True)
        raise typer.Exit(INTERRUPTED)
    summary = {"run_folder": str(folder), "status": "done", **final}
    if as_json:
        emit_json(summary)
    else:
        typer.echo(
            f"{folder}: success {100 * final['success_rate']:.0f}% over {final['episodes']} "
            f"episodes, reward {final['reward_norm']:.1f}/100, {final['atomic_steps']} "
            f"atomic steps, {final['wall_s']:.0f} s",
            err=True,
        )


def read_sketch(source: Path) -> list[str]:
    """The primitives of `--sketch FILE_OR_RUN` (exits 2 with one line if it has none)."""
    if source.is_dir():
        from maple_cli.cli.report import run_sketch

        return list(run_sketch(source)["sketch"])
    from maple_cli.spec.reader import YamlProblem, parse_yaml

    try:
        data, _, _ = parse_yaml(source.read_text(), str(source))
    except FileNotFoundError:
        fail([f"--sketch {source}: no such file or run folder"])
    except (OSError, UnicodeDecodeError) as e:
        fail([f"--sketch {source}: cannot read it ({type(e).__name__})"])
    except YamlProblem as e:
        fail([f"--sketch {source}:{e.line + 1}:{e.col + 1}: {e.message}"])
    if isinstance(data, dict):
        data = data.get("sketch")
    if not (isinstance(data, list) and data and all(isinstance(p, str) and p for p in data)):
        hint = "e.g. [grasp, reach, release], or `maple sketch --json`'s output"
        fail([f"--sketch {source}: give a list of primitive names ({hint})"])
    return data


def register(app: typer.Typer) -> None:
    """Add this module's commands to the app."""
    app.command("run")(run)
