"""`sweep.json` at the root of a runs folder: the grid and the state of each run.

Written by the sweep driver only (each run writes only its own folder), atomically (temp
file + rename) after every change, so `maple report` and a second `maple sweep` can read
it at any moment. Entries of earlier sweeps into the same folder are kept.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from maple_cli.sweep.grid import Grid, RunItem

MANIFEST = "sweep.json"
STATES = ("pending", "running", "done", "failed")
OUTCOME = ("state", "started", "finished", "wall_s", "returncode", "error", "host")
"""Fields of an entry that a later sweep keeps (a skipped run keeps its timings)."""


def now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def write_json_atomic(path: Path, data: Any) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    os.replace(tmp, path)


def log_path(runs_dir: Path, item: RunItem) -> Path:
    """Per-run stdout+stderr of the `maple run` process, kept outside its run folder."""
    return runs_dir / "logs" / f"{item.key}.log"


class Manifest:
    """The manifest document; `entry(key)` is a run's mutable record."""

    def __init__(self, runs_dir: Path, grid: Grid, *, backend: str, command: list[str]):
        self.runs_dir = runs_dir
        self.path = runs_dir / MANIFEST
        old = self._read_old()
        entries = {e["key"]: e for e in old.get("grid", []) if isinstance(e, dict) and "key" in e}
        for item in grid.items:
            kept = {k: v for k, v in entries.get(item.key, {}).items() if k in OUTCOME}
            entries[item.key] = {**self._new_entry(item), **kept}
        self.doc: dict[str, Any] = {
            "version": 1,
            "created": old.get("created", now()),
            "updated": now(),
            "command": command,
            "backend": backend,
            "specs": grid.specs,
            "baselines": grid.baselines,
            "seeds": grid.seeds,
            "budget": grid.budget,
            "overrides": grid.overrides,
            "demos": grid.demos,
            "summary": {},
            "grid": list(entries.values()),
        }
        self._by_key = {e["key"]: e for e in self.doc["grid"]}
        self.t_start: dict[str, float] = {}

    def _read_old(self) -> dict[str, Any]:
        try:
            doc = json.loads(self.path.read_text())
        except (OSError, ValueError):
            return {}
        return doc if isinstance(doc, dict) else {}

    def _new_entry(self, item: RunItem) -> dict[str, Any]:
        return {
            **item.describe(),
            "log": str(log_path(self.runs_dir, item).relative_to(self.runs_dir)),
            "state": "pending",
            "started": None,
            "finished": None,
            "wall_s": None,
            "returncode": None,
            "error": None,
            "host": None,
        }

    def entry(self, key: str) -> dict[str, Any]:
        return self._by_key[key]

    def set(self, key: str, **fields: Any) -> None:
        self._by_key[key].update(fields)

    def counts(self, keys: list[str] | None = None) -> dict[str, int]:
        entries = self.doc["grid"] if keys is None else [self._by_key[k] for k in keys]
        out = {s: 0 for s in STATES}
        for e in entries:
            out[e["state"]] = out.get(e["state"], 0) + 1
        out["total"] = len(entries)
        return out

    def save(self) -> None:
        self.doc["updated"] = now()
        self.doc["summary"] = self.counts()
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        write_json_atomic(self.path, self.doc)
