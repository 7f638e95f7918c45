"""One grid cell as a job: the `maple run` command line, its execution, its outcome.

`execute` is what a worker runs, in the local pool or as a Ray task: it starts the run as
a child process, sends its output to a log file and returns a plain dict, so both
backends ship the same thing.
"""

from __future__ import annotations

import ctypes
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from maple_cli import run_folder as rf
from maple_cli.sweep.grid import RunItem

RUN_COMMAND = ("-m", "maple_cli", "run")
"""`maple run` as arguments of the worker's Python (its own interpreter on a Ray node)."""


@dataclass
class Job:
    key: str
    argv: list[str]
    """Arguments after the Python interpreter."""
    run_dir: str
    log: str
    threads: int = 1
    env: dict[str, str] = field(default_factory=dict)


def make_job(
    item: RunItem,
    runs_dir: Path,
    log: Path,
    *,
    budget: str | None,
    overrides: list[str],
    resume: bool,
    threads: int = 1,
    run_command: tuple[str, ...] = RUN_COMMAND,
) -> Job:
    argv = [*run_command, item.spec, "--baseline", item.baseline, "--seed", str(item.seed)]
    argv += ["--runs-dir", str(runs_dir.resolve()), "--threads", str(threads)]
    if budget:
        argv += ["--budget", budget]
    for kv in overrides:
        argv += ["--set", kv]
    if item.demos:
        argv += ["--demos", item.demos]
    if resume:
        argv.append("--resume")
    return Job(item.key, argv, str(runs_dir.resolve() / item.run_dir), str(log.resolve()), threads)


def run_status(run_dir: Path) -> tuple[str, dict[str, Any] | None]:
    """The sweep's reading of `run_folder.folder_state`: absent | done | failed | running
    (its process alive) | killed (status running, pid dead; also a folder without
    run.json: the run died while starting) | stopped (stopped at a checkpoint, or a status
    this version does not know: resumable) | damaged (run.json does not parse: `--resume`
    would refuse it; the dict then holds only `error`)."""
    st = rf.folder_state(run_dir)
    if st.state == "unreadable":
        return "damaged", {"error": st.why}
    state = {"partial": "killed", "unknown": "stopped"}.get(st.state, st.state)
    return state, st.info


try:
    _PRCTL = ctypes.CDLL(None).prctl  # looked up here: the child after fork only calls it
except (OSError, AttributeError):
    _PRCTL = None


def _die_with_parent() -> None:
    """In the child: get SIGINT (the runner checkpoints on it) if the worker dies."""
    if _PRCTL is not None:
        _PRCTL(1, int(signal.SIGINT))  # PR_SET_PDEATHSIG


def _last_line(log: Path) -> str:
    try:
        with log.open("rb") as f:
            f.seek(max(0, f.seek(0, os.SEEK_END) - 8192))
            lines = [ln.strip() for ln in f.read().decode(errors="replace").splitlines()]
    except OSError:
        return ""
    lines = [ln for ln in lines if ln and not ln.startswith("#")]
    return lines[-1][:500] if lines else ""


def execute(
    job: Job | dict[str, Any], on_spawn: Callable[[subprocess.Popen], None] | None = None
) -> dict[str, Any]:
    """Run the job's `maple run` to its end; returns state, timings, error, host."""
    if isinstance(job, dict):
        job = Job(**job)
    log = Path(job.log)
    log.parent.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, **job.env}
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # the CPUs the run holds, no more
        env[var] = str(job.threads)
    cmd = [sys.executable, *job.argv]
    started = time.time()
    host = socket.gethostname()
    with log.open("a") as out:  # a resumed run keeps its earlier output above
        out.write(f"# {time.strftime('%Y-%m-%dT%H:%M:%S')} on {host}: {' '.join(cmd)}\n")
        out.flush()
        try:
            proc = subprocess.Popen(
                cmd,
                stdout=out,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env=env,
                preexec_fn=_die_with_parent,
            )
        except OSError as exc:
            return _result(job, "failed", started, None, f"cannot start: {exc}", host)
        if on_spawn is not None:
            on_spawn(proc)
        try:
            rc = proc.wait()
        except BaseException:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
            raise
    status, doc = run_status(Path(job.run_dir))
    if rc == 0 and status == "done":
        return _result(job, "done", started, rc, None, host)
    error = (doc or {}).get("error") if status == "failed" else None
    if not error:
        error = _last_line(log) or f"maple run exited with code {rc}"
        if rc == 0:
            error = f"exited 0 but run.json status is {status}: {error}"
    return _result(job, "failed", started, rc, str(error), host)


def _result(
    job: Job, state: str, started: float, rc: int | None, error: str | None, host: str
) -> dict[str, Any]:
    return {
        "key": job.key,
        "state": state,
        "started": started,
        "finished": time.time(),
        "returncode": rc,
        "error": error,
        "host": host,
    }


def as_dict(job: Job) -> dict[str, Any]:
    return asdict(job)
