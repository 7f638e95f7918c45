"""`maple sweep`: a grid of (spec x baseline x seed) runs on a local pool or a Ray cluster."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from maple_cli.cli import common
from maple_cli.cli.common import OK, RUNTIME_ERROR, emit_json, fail, stdout
from maple_cli.spec.errors import SpecError
from maple_cli.sweep import BackendError, GridError, Options, describe, discover_specs, expand, plan
from maple_cli.sweep import run as run_sweep

stderr = Console(stderr=True, highlight=False, soft_wrap=True)
"""One line per message (no wrapping), so a run's error and log path stay greppable."""


def sweep(
    specs: list[Path] = typer.Argument(
        None, help="Task specs; default: every task spec in specs/.", show_default=False
    ),
    baselines: str = typer.Option("all", "--baselines", help="all, or names: maple,atomic."),
    seeds: str = typer.Option("0", "--seeds", help="Seeds: a range 0-4 or a list 0,3."),
    budget: str = typer.Option(
        "quick", "--budget", help="smoke | quick | cpu | paper (budgets.yaml)."
    ),
    sets: list[str] = typer.Option([], "--set", help="Override for every run: key=VALUE."),
    runs_dir: Path = typer.Option(Path("runs"), "--runs-dir", help="Root of the run folders."),
    workers: int = typer.Option(
        0, "--workers", help="Runs at once (local; ray without --address): default all CPUs."
    ),
    backend: str = typer.Option("local", "--backend", help="local (process pool) or ray."),
    address: str | None = typer.Option(
        None, "--address", help="Ray cluster to join: auto or host:port (default: start one)."
    ),
    cpus_per_run: float = typer.Option(1.0, "--cpus-per-run", help="CPUs each run holds."),
    gpus_per_run: float = typer.Option(
        1.0, "--gpus-per-run", help="GPUs each run of a device: cuda spec holds (Ray)."
    ),
    resume: bool = typer.Option(
        False, "--resume", help="Continue killed or failed runs from their checkpoints."
    ),
    demos: bool = typer.Option(
        False,
        "--demos",
        help="Beyond the paper: each run starts its warm-up with its task's scripted plan "
        "(specs/plans/<spec>.yaml; as maple run --demos); baselines become <baseline>_demos.",
    ),
    dry_run: bool = typer.Option(False, "--dry-run", help="List the grid; run nothing."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON document on stdout."),
) -> None:
    """Run every (spec, baseline, seed) as its own `maple run` process; exit 0 iff all finish.

    Finished runs are skipped, so the same command continues an interrupted sweep. The
    manifest runs/sweep.json holds each run's state, timings, error and log path.
    """
    if backend not in ("local", "ray"):
        fail([f"--backend '{backend}': choose local or ray"])
    if address and backend != "ray":
        fail(["--address joins a Ray cluster: add --backend ray"])
    if workers < 0 or not 0 < cpus_per_run < 1e6 or not 0 <= gpus_per_run < 1e6:
        fail(["--workers, --cpus-per-run and --gpus-per-run must be positive and finite"])
    common.require_output_folder("--runs-dir", runs_dir)
    try:
        paths = list(specs) if specs else discover_specs(Path("specs"))
        first: dict[Path, Path] = {}
        for p in paths:  # each spec once, where it first appears
            first.setdefault(p.resolve(), p)
        paths = list(first.values())
        _check_files(paths)
        grid = expand(paths, baselines, seeds, budget, sets, demos)
    except (GridError, SpecError) as exc:
        fail(exc.errors)
    too_big = sorted({i.seed for i in grid.items if i.seed > common.MAX_SEED})
    if too_big:
        fail([f"--seeds '{seeds}': seed {too_big[0]} is above {common.MAX_SEED}, the largest"])
    common.require_output_folder(
        "--runs-dir", runs_dir, *(runs_dir / i.run_dir for i in grid.items)
    )
    n_workers = workers or max(1, int((os.cpu_count() or 1) // cpus_per_run))
    opts = Options(
        runs_dir=runs_dir,
        workers=n_workers,
        backend=backend,
        address=address,
        resume=resume,
        cpus_per_run=cpus_per_run,
        gpus_per_run=gpus_per_run,
    )
    if dry_run:
        listing = describe(grid, plan(grid, runs_dir, resume), opts)
        if as_json:
            emit_json(listing)
        else:
            _print_listing(listing)
        raise typer.Exit(OK)
    try:
        manifest = run_sweep(grid, opts, console=stderr, command=["maple", *sys.argv[1:]])
    except BackendError as exc:
        fail([str(exc)])
    keys = [item.key for item in grid.items]
    entries = [manifest.entry(k) for k in keys]
    bad = [e for e in entries if e["state"] != "done"]
    counts = manifest.counts(keys)
    if as_json:
        emit_json(
            {"ok": not bad, "manifest": str(manifest.path), "summary": counts, "runs": entries}
        )
    stderr.print(
        f"sweep: {counts['done']}/{counts['total']} done, {counts['failed']} failed; "
        f"manifest {manifest.path}"
    )
    for e in bad:
        stderr.print(
            f"[red]not finished[/]: {e['key']}: {e['error'] or e['state']} "
            f"(log: {runs_dir / e['log']})"
        )
    raise typer.Exit(RUNTIME_ERROR if bad else OK)


def _check_files(paths: list[Path]) -> None:
    """Every spec file must pass `maple validate` as written, as for `maple run` (the grid's
    merged specs are validated by `expand`)."""
    errors: list[str] = []
    for path in paths:
        if not path.exists():
            continue  # `expand` names every missing file at once
        try:
            common.load_checked(path)
        except SpecError as exc:
            errors.extend(exc.errors)
    if errors:
        raise SpecError(errors)


def _print_listing(listing: dict) -> None:
    table = Table(title=f"{listing['total']} runs, {listing['to_launch']} to launch")
    for col in ("run", "task", "device", "action"):
        table.add_column(col)
    for r in listing["grid"]:
        action = r["action"] + (f" ({r['reason']})" if r["reason"] else "")
        table.add_row(r["key"], r["task"], r["device"], action)
    stdout.print(table)


def register(app: typer.Typer) -> None:
    """Add this module's commands to the app."""
    app.command("sweep")(sweep)
