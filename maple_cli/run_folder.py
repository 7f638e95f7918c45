"""The run folder's rules, in one place: its layout, its status and liveness, its I/O.

The runner writes run folders, `maple sweep` decides from them what to launch, `maple
report` reads them; all three use this module, so they agree on where a run lives
(`<runs>/<name>/<baseline>/seed_<n>/`, `run_key`), on what state a folder is in
(`folder_state`) and on how its files are read.

A run folder (docs/contracts.md) must survive a kill at any instant: every file that is
rewritten goes through a temporary file and os.replace, and metrics.jsonl is append-only
(truncated back to the checkpoint on resume).

Kept free of heavy imports (torch is imported where a checkpoint is read or written): the
report and the sweep driver use it and must not load torch or robosuite.
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import yaml

import maple_cli

if TYPE_CHECKING:
    from maple_cli.spec.schema import ExperimentSpec

CHECKPOINT = Path("checkpoints") / "latest.pt"
RUN_JSON = "run.json"
SPEC_YAML = "spec.yaml"
PROJECT_ROOT = Path(__file__).resolve().parents[1]


class RunFolderError(Exception):
    """The run folder cannot be used as asked (bad input: exit 2)."""

    def __init__(self, message: str, why: str | None = None):
        super().__init__(message)
        self.why = why or message
        """The cause alone, short (for a report line)."""


# ----------------------------------------------------------------------------- layout
def run_key(name: str, baseline: str, seed: int) -> str:
    """`<name>/<baseline>/seed_<n>`: a run folder relative to its runs folder, and the key
    of the run in a sweep manifest and a report."""
    return f"{name}/{baseline}/seed_{seed}"


def parse_run_key(parts: tuple[str, ...]) -> tuple[str, str, str] | None:
    """(name, baseline, seed text) from the last three parts of a run folder's path, or
    None when they are not laid out as `run_key` writes them."""
    if len(parts) < 3 or not parts[-1].startswith("seed_"):
        return None
    return parts[-3], parts[-2], parts[-1][len("seed_") :]


def run_folder(runs_dir: Path, spec: ExperimentSpec) -> Path:
    """runs/<spec name>/<baseline>/seed_<n>/."""
    return Path(runs_dir) / run_key(spec.name, spec.baseline, spec.seed)


# ----------------------------------------------------------------------------- liveness
def pid_alive(pid: Any) -> bool:
    """Whether a process with this id runs on this machine (a zombie does not)."""
    if isinstance(pid, bool) or not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):
        return False
    except PermissionError:
        return True
    try:  # a killed child that its parent has not reaped yet is a zombie
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except (OSError, IndexError):
        return True


# ----------------------------------------------------------------------------- run.json
def short_reason(e: BaseException) -> str:
    """An exception as a short clause: its type and the first sentence of its first line."""
    text = (str(e).splitlines() or [""])[0].split(". ")[0]
    return f"{type(e).__name__}: {text[:160]}"


def damaged(path: Path, why: str) -> RunFolderError:
    return RunFolderError(
        f"{path}: damaged ({why}); the run cannot be resumed: delete its folder to start over",
        why,
    )


def unreadable(path: Path, e: OSError) -> RunFolderError:
    why = short_reason(e)
    return RunFolderError(f"{path}: cannot be read ({why}); check the file and its access", why)


def read_run_file(path: Path, keys: tuple[str, ...] = ()) -> dict[str, Any]:
    """A run folder's JSON file as a dict holding `keys`; RunFolderError names it if not
    (damaged: it does not parse; unreadable: the file system refused, nothing is wrong with
    the run)."""
    try:
        text = Path(path).read_text()
    except UnicodeDecodeError as e:
        raise damaged(path, short_reason(e)) from None
    except OSError as e:
        raise unreadable(path, e) from None
    try:
        doc = json.loads(text)
    except ValueError as e:
        raise damaged(path, short_reason(e)) from None
    if not isinstance(doc, dict):
        raise damaged(path, "not a JSON object")
    missing = [k for k in keys if k not in doc]
    if missing:
        raise damaged(path, f"no {', '.join(missing)}")
    return doc


# ----------------------------------------------------------------------------- status
FOLDER_STATES = (
    "absent", "partial", "unreadable", "running", "killed", "stopped", "done", "failed",
    "unknown",
)  # fmt: skip
"""What a run folder can be in (see `folder_state`)."""


@dataclass(frozen=True)
class FolderState:
    """A run folder's state, the run.json it was read from, and why run.json could not be
    read (state "unreadable")."""

    state: str
    info: dict[str, Any] | None = None
    why: str | None = None


def info_state(info: dict[str, Any]) -> str:
    """The one rule for a run's state from its run.json: status "running" is `running` while
    its pid is alive on this machine and `killed` once it is not; "stopped" (Ctrl-C or
    SIGTERM after a checkpoint), "done" and "failed" are themselves; anything else is
    `unknown`."""
    status = info.get("status")
    if status == "running":
        return "running" if pid_alive(info.get("pid")) else "killed"
    if status in ("stopped", "done", "failed"):
        return str(status)
    return "unknown"


def folder_state(folder: Path) -> FolderState:
    """`absent` (no folder, or an empty one), `partial` (files but no run.json: the run
    died while starting), `unreadable` (run.json does not parse or is not an object), or
    the state `info_state` reads from run.json."""
    folder = Path(folder)
    path = folder / RUN_JSON
    if not path.is_file():
        try:
            partial = folder.is_dir() and any(folder.iterdir())
        except OSError:
            partial = True
        return FolderState("partial" if partial else "absent")
    try:
        info = read_run_file(path)
    except RunFolderError as e:
        return FolderState("unreadable", None, e.why)
    return FolderState(info_state(info), info)


def read_info(folder: Path) -> dict[str, Any] | None:
    """A run folder's run.json, or None when it is missing or unreadable (for progress
    displays, which must not fail on a folder being written)."""
    try:
        return read_run_file(Path(folder) / RUN_JSON)
    except RunFolderError:
        return None


def check_folder(folder: Path, resume: bool) -> str:
    """Whether `maple run` may use the folder: 'fresh', 'resume' or 'done'; raises
    RunFolderError when it must not (a started run without --resume, --resume with no
    run, a run whose process still runs, a damaged run.json, a started run without its
    spec.yaml)."""
    folder = Path(folder)
    st = folder_state(folder)
    if st.state in ("absent", "partial"):
        if st.state == "absent" and resume:
            raise RunFolderError(
                f"{folder}: no run to resume here; check --runs-dir and --seed, or run "
                f"without --resume to start one"
            )
        if st.state == "partial" and not resume:
            raise RunFolderError(
                f"{folder}: exists and is not empty; pass --resume, choose another "
                f"--runs-dir or --seed, or delete the folder"
            )
        return "fresh"
    # unreadable: read again to raise the error that names what is wrong with it
    info = st.info if st.info is not None else read_run_file(folder / RUN_JSON)
    status = info.get("status", "unknown")
    if not resume:
        what = "finished" if status == "done" else f"started (status {status})"
        raise RunFolderError(
            f"{folder}: a run was already {what} here; pass --resume to continue it, or "
            f"choose another --runs-dir or --seed, or delete the folder"
        )
    pid = info.get("pid")
    if st.state == "running" and pid != os.getpid():
        raise RunFolderError(f"{folder}: process {pid} is still running this run; stop it first")
    if not (folder / SPEC_YAML).is_file():
        # the runner writes spec.yaml before run.json: without it the resumed spec is unchecked
        raise damaged(folder / SPEC_YAML, "missing")
    return "done" if st.state == "done" else "resume"


def now_iso() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def atomic_write(path: Path, write: Callable[[BinaryIO], object]) -> None:
    """Write via a temp file in the same folder, fsync, then os.replace: readers see the
    old file or the new one, never half of it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """atomic_write of a byte string."""
    atomic_write(path, lambda f: f.write(data))


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2) + "\n").encode())


def read_json(path: Path) -> Any:
    return json.loads(Path(path).read_text())


def spec_to_yaml(spec: ExperimentSpec) -> str:
    return yaml.safe_dump(spec.model_dump(mode="json"), sort_keys=False)


def git_revision() -> str | None:
    """HEAD of the checkout the package runs from, '+dirty' if tracked files differ; None
    for an installed package (no .git beside it: git would report whatever repository
    happens to contain site-packages)."""
    if not (PROJECT_ROOT / ".git").exists():
        return None

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args],
            cwd=PROJECT_ROOT,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()

    try:
        rev = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None
    return rev + ("+dirty" if dirty else "")


def package_version() -> str:
    return maple_cli.__version__


def save_checkpoint(folder: Path, state: dict[str, Any]) -> None:
    """torch.save into latest.pt atomically (temp file, fsync, os.replace)."""
    import torch

    atomic_write(folder / CHECKPOINT, lambda f: torch.save(state, f))


def load_checkpoint(folder: Path) -> dict[str, Any] | None:
    path = folder / CHECKPOINT
    if not path.is_file():
        return None
    import torch

    # Our own file: RNG states and numpy arrays need the full unpickler.
    return torch.load(path, map_location="cpu", weights_only=False)


class MetricsFile:
    """metrics.jsonl: one JSON line per evaluation, appended and fsynced."""

    def __init__(self, path: Path):
        self.path = path

    def append(self, row: dict[str, Any]) -> None:
        with self.path.open("a") as f:
            f.write(json.dumps(row) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def rows(self) -> list[dict[str, Any]]:
        if not self.path.is_file():
            return []
        out = []
        for line in self.path.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                break  # a line cut by a kill: everything after it is lost anyway
        return out

    def truncate(self, n_rows: int) -> None:
        """Keep the first n_rows (those the checkpoint knows about)."""
        rows = self.rows()[:n_rows]
        atomic_write_bytes(self.path, "".join(json.dumps(r) + "\n" for r in rows).encode())
