"""The sweep driver: decide what each grid cell needs, launch it, keep the manifest.

A cell whose run folder says `done` is skipped; a killed one (status running, pid dead)
or a failed one is continued with `--resume` only when the user asks for it, because
`maple run` refuses to run over a started folder without it.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console, Group
from rich.live import Live
from rich.progress_bar import ProgressBar
from rich.table import Table
from rich.text import Text

from maple_cli.run_folder import read_info
from maple_cli.sweep.backends import BackendError, LocalBackend, RayBackend
from maple_cli.sweep.grid import Grid, RunItem
from maple_cli.sweep.job import RUN_COMMAND, Job, make_job, run_status
from maple_cli.sweep.manifest import Manifest, log_path, now


@dataclass
class Options:
    """How to run a grid; `run_command` is `maple run` after the worker's interpreter."""

    runs_dir: Path
    workers: int
    backend: str = "local"
    address: str | None = None
    resume: bool = False
    cpus_per_run: float = 1.0
    gpus_per_run: float = 1.0
    run_command: tuple[str, ...] = RUN_COMMAND


@dataclass
class Step:
    """What the sweep does with one cell: run, resume, skip (done) or block (and why)."""

    item: RunItem
    action: str
    reason: str = ""


def plan(grid: Grid, runs_dir: Path, resume: bool) -> list[Step]:
    steps = []
    for item in grid.items:
        status, doc = run_status(runs_dir / item.run_dir)
        pid = (doc or {}).get("pid")
        if status == "done":
            steps.append(Step(item, "skip", "finished earlier"))
        elif status == "running":
            steps.append(Step(item, "block", f"already running (pid {pid}) outside this sweep"))
        elif status == "damaged":
            why = (doc or {}).get("error")
            steps.append(
                Step(item, "block", f"its run.json is damaged ({why}); delete its folder to rerun")
            )
        elif status in ("killed", "failed", "stopped") and resume:
            steps.append(Step(item, "resume", f"{status} earlier; resuming from its checkpoint"))
        elif status == "killed":
            gone = f"pid {pid} is gone" if pid else "it left no run.json"
            steps.append(
                Step(
                    item,
                    "block",
                    f"killed earlier ({gone}); pass --resume to continue it from its checkpoint",
                )
            )
        elif status == "stopped":
            steps.append(
                Step(item, "block", "stopped at a checkpoint earlier; pass --resume to continue it")
            )
        elif status == "failed":
            err = (doc or {}).get("error") or "no error recorded"
            steps.append(Step(item, "block", f"failed earlier ({err}); pass --resume to retry it"))
        else:
            steps.append(Step(item, "run"))
    return steps


def _job(step: Step, grid: Grid, opts: Options) -> Job:
    """The `maple run` of a step; its torch threads are the CPUs the run holds."""
    return make_job(
        step.item,
        opts.runs_dir,
        log_path(opts.runs_dir, step.item),
        budget=grid.budget,
        overrides=grid.overrides,
        resume=step.action == "resume",
        threads=max(1, int(opts.cpus_per_run)),
        run_command=opts.run_command,
    )


def describe(grid: Grid, steps: list[Step], opts: Options) -> dict[str, Any]:
    """The dry-run listing: every cell, what would happen to it, and its command."""
    runs = []
    for step in steps:
        item = step.item
        job = _job(step, grid, opts)
        runs.append(
            {
                **item.describe(),
                "device": item.device,
                "action": step.action,
                "reason": step.reason,
                "command": ["python", *job.argv],
            }
        )
    return {
        "runs_dir": str(opts.runs_dir),
        "specs": grid.specs,
        "baselines": grid.baselines,
        "seeds": grid.seeds,
        "budget": grid.budget,
        "overrides": grid.overrides,
        "demos": grid.demos,
        "total": len(runs),
        "to_launch": sum(s.action in ("run", "resume") for s in steps),
        "grid": runs,
    }


def _fmt_s(seconds: float | None) -> str:
    if seconds is None:
        return "?"
    seconds = int(seconds)
    h, rest = divmod(seconds, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}"


class View:
    """The live view: counts, a bar, ETA, and the running runs with their epoch."""

    def __init__(
        self, manifest: Manifest, keys: list[str], launched: list[str], workers: int, runs_dir: Path
    ):
        self.manifest = manifest
        self.keys = keys
        self.launched = set(launched)
        self.workers = workers
        self.runs_dir = runs_dir
        self.t0 = time.time()

    def _fraction(self, key: str) -> float:
        doc = read_info(self.runs_dir / self.manifest.entry(key)["run_dir"]) or {}
        epoch, total = doc.get("epoch"), doc.get("total_epochs")
        if isinstance(epoch, int | float) and isinstance(total, int | float) and total > 0:
            return min(max(epoch / total, 0.0), 0.99)
        return 0.0

    def eta(self) -> float | None:
        """Remaining runs x mean run time / workers; running runs count by their epochs."""
        entries = [self.manifest.entry(k) for k in self.launched]
        walls = [e["wall_s"] for e in entries if e["state"] == "done" and e["wall_s"]]
        running = [e for e in entries if e["state"] == "running"]
        fractions = {e["key"]: self._fraction(e["key"]) for e in running}
        if walls:
            mean = sum(walls) / len(walls)
        else:
            t = self.manifest.t_start
            rates = [
                (time.time() - t[e["key"]]) / f
                for e in running
                if (f := fractions[e["key"]]) > 0.02 and e["key"] in t
            ]
            if not rates:
                return None
            mean = sum(rates) / len(rates)
        pending = sum(e["state"] == "pending" for e in entries)
        left = pending + sum(1 - f for f in fractions.values())
        return left * mean / max(1, min(self.workers, len(entries)))

    def __rich__(self) -> Group:
        c = self.manifest.counts(self.keys)
        finished = c["done"] + c["failed"]
        head = Text.assemble(
            ("sweep ", "bold"),
            f"{finished}/{c['total']}  ",
            (f"done {c['done']}", "green"),
            "  ",
            (f"failed {c['failed']}", "red"),
            "  ",
            (f"running {c['running']}", "cyan"),
            f"  pending {c['pending']}  ",
            f"elapsed {_fmt_s(time.time() - self.t0)}  ETA {_fmt_s(self.eta())}",
        )
        bar = ProgressBar(total=max(1, c["total"]), completed=finished, width=60)
        rows = Table.grid(padding=(0, 2))
        for e in self.manifest.doc["grid"]:
            if e["key"] in self.launched and e["state"] == "running":
                doc = read_info(self.runs_dir / e["run_dir"]) or {}
                epoch = f"epoch {doc.get('epoch', '?')}/{doc.get('total_epochs', '?')}"
                t = self.manifest.t_start.get(e["key"])
                rows.add_row(Text(e["key"], "cyan"), epoch, _fmt_s(time.time() - t) if t else "")
        return Group(head, bar, rows)


def _gpus(item: RunItem, opts: Options, backend: LocalBackend | RayBackend) -> float:
    """GPUs a run holds: cuda specs always, auto ones where the cluster has GPUs.

    Ray hides the GPUs from a task that holds none, so an `auto` run without a share
    would train on the CPU of a GPU node.
    """
    if item.device == "cuda" or (item.device == "auto" and backend.gpus > 0):
        return opts.gpus_per_run
    return 0.0


def make_backend(opts: Options) -> LocalBackend | RayBackend:
    if opts.backend == "ray":
        cpus = math.ceil(opts.workers * opts.cpus_per_run)  # a local Ray: `workers` runs at once
        return RayBackend(opts.address, None if opts.address else cpus)
    return LocalBackend(opts.workers)


def _term_as_interrupt() -> Any:
    """SIGTERM (a scheduler's stop) stops the sweep like Ctrl-C: runs checkpoint first."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    return signal.signal(signal.SIGTERM, handler)


def _start_backend(opts: Options, todo: list[Step]) -> LocalBackend | RayBackend:
    backend = make_backend(opts)
    cuda = [s.item.key for s in todo if s.item.device == "cuda"]
    if cuda and opts.backend == "ray" and backend.gpus == 0:
        backend.close()
        raise BackendError(
            f"{cuda[0]} (and {len(cuda) - 1} more) asks for device: cuda but the Ray cluster "
            f"has no GPU; add --set device=cpu or join a cluster with GPUs"
        )
    return backend


def _initial_state(manifest: Manifest, step: Step, runs_dir: Path) -> None:
    key = step.item.key
    if step.action == "skip":
        doc = read_info(runs_dir / step.item.run_dir) or {}
        finished = manifest.entry(key).get("finished") or doc.get("updated")
        manifest.set(key, state="done", error=None, finished=finished)
    elif step.action == "block":
        state = "running" if "already running" in step.reason else "failed"
        manifest.set(key, state=state, error=step.reason)
    else:
        manifest.set(
            key,
            state="pending",
            error=None,
            started=None,
            finished=None,
            wall_s=None,
            returncode=None,
        )


def run(grid: Grid, opts: Options, *, console: Console, command: list[str]) -> Manifest:
    """Run the grid to its end (or to Ctrl-C); the manifest holds every cell's outcome."""
    steps = plan(grid, opts.runs_dir, opts.resume)
    todo = [s for s in steps if s.action in ("run", "resume")]
    backend = _start_backend(opts, todo) if todo else None
    manifest = Manifest(opts.runs_dir, grid, backend=opts.backend, command=command)
    for step in steps:
        _initial_state(manifest, step, opts.runs_dir)
    manifest.save()
    keys = [s.item.key for s in steps]
    skipped = sum(s.action == "skip" for s in steps)
    if skipped:
        console.print(f"sweep: {skipped} of {len(steps)} runs finished earlier, skipped")
    for s in steps:
        if s.action == "block":
            console.print(f"[yellow]sweep: {s.item.key}: {s.reason}[/]")
    if backend is None:
        return manifest
    view = View(manifest, keys, [s.item.key for s in todo], opts.workers, opts.runs_dir)
    open_keys = set()
    old_term = _term_as_interrupt()
    try:
        for s in todo:
            job = _job(s, grid, opts)
            gpus = _gpus(s.item, opts, backend)
            backend.submit(job, num_cpus=opts.cpus_per_run, num_gpus=gpus)
            open_keys.add(s.item.key)
        with Live(view, console=console, refresh_per_second=2, transient=False):
            while open_keys:
                for kind, key, payload in backend.poll(timeout=0.5):
                    _apply(manifest, console, kind, key, payload, open_keys)
                    manifest.save()
    except KeyboardInterrupt:
        console.print("[yellow]sweep: interrupted; stopping the running runs[/]")
        backend.cancel()
        for key in open_keys:
            if manifest.entry(key)["state"] == "running":
                manifest.set(
                    key,
                    state="failed",
                    error="interrupted by the sweep (Ctrl-C); rerun with --resume",
                    finished=now(),
                )
        manifest.save()
    finally:
        manifest.save()
        backend.close()
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
    return manifest


def _apply(
    manifest: Manifest, console: Console, kind: str, key: str, payload: Any, open_keys: set[str]
) -> None:
    entry = manifest.entry(key)
    if kind == "started":
        manifest.set(key, state="running", started=_iso(payload))
        manifest.t_start[key] = payload
        return
    result = payload
    t0 = result.get("started") or manifest.t_start.get(key) or result["finished"]
    manifest.set(
        key,
        state=result["state"],
        started=_iso(t0),
        finished=_iso(result["finished"]),
        wall_s=round(result["finished"] - t0, 2),
        returncode=result.get("returncode"),
        error=result.get("error"),
        host=result.get("host"),
    )
    open_keys.discard(key)
    if result["state"] == "done":
        console.print(f"[green]done[/]   {key}  ({entry['wall_s']:.1f} s)")
    else:
        console.print(
            f"[red]FAILED[/] {key}: {result.get('error')}  (log: "
            f"{manifest.runs_dir / entry['log']})"
        )


def _iso(t: float) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(t))
