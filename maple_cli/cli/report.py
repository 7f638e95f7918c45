"""`maple report` (the paper's table, curves, sketches and f_comp over a runs folder) and
`maple episodes` (the logged episodes of one run). Both read run folders only."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import typer
from rich import box
from rich.table import Table

from maple_cli.cli.common import RUNTIME_ERROR, emit_json, fail, stderr, stdout

FORMATS = ("table", "markdown", "csv", "json")


def _write_report(rep, folder: Path) -> list[Path]:
    """report.md/.json/.csv and the PNGs, all or none: written in a temporary folder inside
    `folder`, then renamed into place. Returns the figures' final paths."""
    from maple_cli.report.plots import plot_all, plot_skill_maps
    from maple_cli.report.render import to_csv, to_json, to_markdown

    folder.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".report-", dir=folder))
    try:
        made = plot_all(rep.curves, rep.success_curves, rep.tasks, rep.methods, tmp)
        made += plot_skill_maps(rep.skills, tmp)
        figures = [folder / f.name for f in made]
        (tmp / "report.md").write_text(to_markdown(rep, figures, base=folder))
        (tmp / "report.json").write_text(to_json(rep, figures))
        (tmp / "report.csv").write_text(to_csv(rep))
        names = sorted(p.name for p in tmp.iterdir())
        clashes = [str(folder / n) for n in names if (folder / n).is_dir()]
        if clashes:
            fail([f"{c}: is a folder where the report writes a file; move it" for c in clashes])
        for n in names:
            os.replace(tmp / n, folder / n)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return figures


def report(
    runs_dir: Path = typer.Argument(..., help="A runs folder, e.g. runs/ (searched recursively)."),
    fmt: str = typer.Option("table", "--format", "-f", help="table | markdown | csv | json."),
    out: Path | None = typer.Option(
        None, "--out", help="Folder for report.md/.json/.csv and the PNGs [RUNS_DIR/report]."
    ),
    top: int = typer.Option(3, "--top", min=1, help="Most frequent sketches shown per cell."),
    deep: bool = typer.Option(False, "--deep", help="Read every log segment to find damage."),
    paper: bool = typer.Option(
        False, "--paper", help="Add the paper's success rates beneath each method it reports."
    ),
    no_files: bool = typer.Option(False, "--no-files", help="Print only; write nothing."),
    as_json: bool = typer.Option(False, "--json", help="Same as --format json."),
) -> None:
    """Success table (tasks x methods, mean ± std over seeds), learning curves, task
    sketches, f_comp and the sweep's health."""
    if as_json:
        fmt = "json"
    if fmt not in FORMATS:
        fail([f"--format '{fmt}' is not one of {', '.join(FORMATS)}"])
    if not runs_dir.is_dir():
        what = "is a file, not a folder" if runs_dir.exists() else "no such folder"
        fail([f"{runs_dir}: {what}; pass the folder `maple run`/`maple sweep` wrote to"])
    folder = out if out is not None else runs_dir / "report"
    if not no_files and folder.exists() and not folder.is_dir():
        fail([f"--out {folder}: is a file; give a folder for the report"])
    try:
        from maple_cli.report.aggregate import build_report
        from maple_cli.report.load import load_runs
        from maple_cli.report.render import print_table, to_csv, to_json, to_markdown

        runs, warnings = load_runs(runs_dir, deep=deep)
        if not runs:
            fail([f"{runs_dir}: no run folders (none holds a run.json); run `maple run` first"])
        rep = build_report(runs, runs_dir, warnings, top=top, paper=paper)
        figures: list[Path] = []
        if not no_files:
            figures = _write_report(rep, folder)
    except typer.Exit:
        raise
    except OSError as e:
        fail([f"cannot write the report: {e}"], RUNTIME_ERROR)
    except Exception as e:  # a report must never end in a traceback
        if os.environ.get("MAPLE_DEBUG"):
            raise
        fail([f"report failed: {type(e).__name__}: {e} (MAPLE_DEBUG=1 shows where)"], RUNTIME_ERROR)

    if fmt == "table":
        print_table(rep, figures, stdout)
    elif fmt == "markdown":
        stdout.file.write(to_markdown(rep, figures, base=Path.cwd()))
    elif fmt == "csv":
        stdout.file.write(to_csv(rep))
    else:
        stdout.file.write(to_json(rep, figures))
    if fmt != "table":
        for line in rep.health + rep.warnings:
            stderr.print(f"warning: {line}", markup=False, soft_wrap=True)
    if not no_files:
        stderr.print(
            f"wrote {folder}/report.md, report.json, report.csv, {len(figures)} PNG(s)",
            soft_wrap=True,
        )


def episodes(
    run: Path = typer.Argument(..., help="A run folder, e.g. runs/lift/maple/seed_0."),
    eval_only: bool = typer.Option(False, "--eval", help="Evaluation episodes only."),
    last: int | None = typer.Option(None, "--last", min=1, help="Only the last N episodes."),
    video: int | None = typer.Option(
        None,
        "--video",
        min=0,
        metavar="N",
        help="Run logged episode #N again from its seed and calls and film it "
        "(to RUN/videos/episode_N.mp4, or --out).",
    ),
    out: Path | None = typer.Option(None, "--out", help="With --video: the MP4 to write."),
    camera: str | None = typer.Option(
        None, "--camera", help="With --video: a camera of the task (default: the run's)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON document."),
) -> None:
    """The run's logged episodes: sketch, return and success (from its MCAP segments);
    --video N films one of them again."""
    from maple_cli.logging.readers import episodes_dir, read_episodes
    from maple_cli.report.compositionality import show

    if not run.is_dir():
        what = "is a file, not a folder" if run.exists() else "no such folder"
        fail([f"{run}: {what}; pass a run folder like runs/lift/maple/seed_0"])
    if not any(episodes_dir(run).glob("segment_*.mcap")):
        fail([f"{run}: no episode logs (episodes/segment_*.mcap); was logging.mcap off?"])
    for name, given in (("--out", out), ("--camera", camera)):
        if given is not None and video is None:
            fail([f"{name}: give --video N too (the episode to film)"])
    if video is not None:
        _film(run, video, out, camera, as_json)
        return
    got = read_episodes(run)
    for i, e in enumerate(got.episodes):
        e["index"] = i
    rows = [e for e in got.episodes if not eval_only or e.get("mode") == "eval"]
    rows = rows[-last:] if last else rows
    for w in got.warnings:
        stderr.print(f"warning: {w}", markup=False, soft_wrap=True)
    if as_json:
        emit_json({"run": str(run), "episodes": rows, "warnings": got.warnings})
        return
    t = Table(
        title=f"{len(rows)} of {len(got.episodes)} logged episodes",
        caption=str(run),
        box=box.SIMPLE_HEAD,
        pad_edge=False,
    )
    for h in ("#", "epoch", "episode", "calls", "steps", "return", "task r", "norm", "ok"):
        t.add_column(h, justify="left" if h in ("episode", "ok") else "right", no_wrap=True)
    t.add_column("sketch", ratio=1)

    def num(x: object) -> str:
        return f"{x:.2f}" if isinstance(x, int | float) and not isinstance(x, bool) else "-"

    for e in rows:
        ok = e.get("success")
        t.add_row(
            str(e["index"]), str(e.get("epoch", "-")),
            f"{e.get('mode', '-')} {e.get('episode', '-')}",
            str(e.get("calls", "-")), str(e.get("atomic_steps", "-")),
            num(e.get("return")), num(e.get("task_reward")), num(e.get("reward_norm")),
            "yes" if ok else "no" if ok is not None else "-", show(e.get("sketch") or []),
        )  # fmt: skip
    stdout.print(t)


def _film(run: Path, index: int, out: Path | None, camera: str | None, as_json: bool) -> None:
    """`maple episodes RUN --video N`: replay, check against the log, write the MP4."""
    from maple_cli.cli.rollout import video_problem
    from maple_cli.logging.video import write_mp4
    from maple_cli.replay import ReplayError, replay
    from maple_cli.run_folder import RunFolderError

    out = out if out is not None else run / "videos" / f"episode_{index}.mp4"
    problem = video_problem(out)
    if problem:
        fail([problem.replace("--video", "--out", 1)])
    try:  # replay() reads and checks the log before it builds the task
        got = replay(run, index, camera)
    except (ReplayError, RunFolderError) as exc:
        fail([str(exc)])
    write_mp4(out, got.frames, got.fps)
    doc = {
        "run": str(run),
        "episode": index,
        "mode": got.episode.get("mode"),
        "seed": got.episode.get("seed"),
        "calls": got.calls,
        "frames": len(got.frames),
        "video": str(out),
        "matches_log": not got.mismatches,
        "mismatches": got.mismatches,
    }
    if as_json:
        emit_json(doc)
        return
    stdout.print(f"wrote {out} ({len(got.frames)} frames, {got.calls} calls)", soft_wrap=True)
    if got.mismatches:
        stderr.print(
            f"warning: the replay departs from the log: {'; '.join(got.mismatches[:3])}",
            markup=False,
            soft_wrap=True,
        )
    else:
        stdout.print("the replay matches the log call by call", soft_wrap=True)


def sketch(
    run: Path = typer.Argument(
        ..., help="A finished run folder, e.g. runs/pick_place_can/maple/seed_0."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON document."),
) -> None:
    """The run's task sketch: of its final evaluation's solved episodes, each cut after the
    call that solved the task, the sketch with the lowest total edit distance to the others
    (the paper's sketch for transfer)."""
    from maple_cli.report.compositionality import show

    doc = run_sketch(run)
    if as_json:
        emit_json(doc)
        return
    stdout.print(show(doc["sketch"]), markup=False, soft_wrap=True)
    stderr.print(f"medoid of {doc['solved']} solved sketches ({doc['source']}); total edit "
                 f"distance {doc['total_distance']}", markup=False, soft_wrap=True)  # fmt: skip


def run_sketch(run: Path) -> dict:
    """The medoid of a finished run's solved final sketches (`maple sketch`, and `maple run
    --sketch RUN`); exits 2 with one line when the run has none."""
    from maple_cli import run_folder as rf
    from maple_cli.report.compositionality import medoid
    from maple_cli.report.load import load_runs

    if not run.is_dir():
        what = "is a file, not a folder" if run.exists() else "no such folder"
        fail([f"{run}: {what}; pass a run folder like runs/pick_place_can/maple/seed_0"])
    if not (run / rf.RUN_JSON).is_file():
        fail([f"{run}: no run.json; pass one run's folder (<runs>/<name>/<baseline>/seed_<n>)"])
    runs, _ = load_runs(run)
    mine = [r for r in runs if r.path.resolve() == run.resolve()]
    if not mine:
        fail([f"{run}: not a readable run folder; see `maple report {run}` for why"])
    solved, source = mine[0].solved_eval_sketches()
    if not solved:
        fail([f"{run}: no solved episode in its final evaluation ({source}); a sketch needs "
              "at least one success: train longer or pick another run"])  # fmt: skip
    i, total = medoid(solved)
    return {"run": str(run), "sketch": solved[i], "source": source, "solved": len(solved),
            "total_distance": total}  # fmt: skip


def register(app: typer.Typer) -> None:
    """Add this module's commands to the app."""
    app.command("report")(report)
    app.command("episodes")(episodes)
    app.command("sketch")(sketch)
