"""Run-folder I/O: atomic writes, run.json, metrics.jsonl, checkpoints, provenance.

A run folder (`runs/<spec>/<baseline>/seed_<n>/`, docs/contracts.md) must survive a kill at
any instant: every file that is rewritten goes through a temporary file and os.replace,
and metrics.jsonl is append-only (truncated back to the checkpoint on resume).
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, BinaryIO

import torch
import yaml

import maple_cli
from maple_cli.spec.schema import ExperimentSpec

CHECKPOINT = Path("checkpoints") / "latest.pt"
PROJECT_ROOT = Path(__file__).resolve().parents[1]


def run_folder(runs_dir: Path, spec: ExperimentSpec) -> Path:
    """runs/<spec name>/<baseline>/seed_<n>/."""
    return Path(runs_dir) / spec.name / spec.baseline / f"seed_{spec.seed}"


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
    """HEAD of the checkout the package runs from, '+dirty' if tracked files differ."""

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
    atomic_write(folder / CHECKPOINT, lambda f: torch.save(state, f))


def load_checkpoint(folder: Path) -> dict[str, Any] | None:
    path = folder / CHECKPOINT
    if not path.is_file():
        return None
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
