"""Loading run folders (docs/contracts.md, "The run folder") for the report.

Reads files only: run.json, metrics.jsonl, final.json, the episode segments, and the
sweep manifest when there is one. A bad or missing file becomes an issue line on its run,
never an exception, so that a partial sweep reports what it has.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from maple_cli import run_folder as rf
from maple_cli.logging.readers import is_closed, read_calls, read_episodes, segment_paths
from maple_cli.logging.salvage import salvage


@dataclass
class Run:
    path: Path
    info: dict[str, Any]
    """run.json (with name, task, baseline and seed filled in from the path if absent)."""
    metrics: list[dict[str, Any]] = field(default_factory=list)
    final: dict[str, Any] | None = None
    state: str = "done"
    """done | running | killed | stopped | failed | unknown: run_folder.folder_state's
    rule, with a run.json that cannot be read counted as unknown."""
    issues: list[str] = field(default_factory=list)
    segments: list[Path] = field(default_factory=list)

    @property
    def name(self) -> str:
        return str(self.info["name"])

    @property
    def task(self) -> str:
        return str(self.info["task"])

    @property
    def baseline(self) -> str:
        return str(self.info["baseline"])

    @property
    def seed(self) -> int:
        return int(self.info["seed"])

    @property
    def label(self) -> str:
        return rf.run_key(self.name, self.baseline, self.seed)

    def solved_eval_sketches(self) -> tuple[list[list[str]], str]:
        """Sketches of the solved episodes of the final evaluation, each cut after the call
        that first solved the task (an episode runs on to its time limit after a success;
        the paper's sketches are of trajectories that solved it), and where they came from:
        final.json's `solved_calls`, else the last evaluation in the MCAP logs; a record
        with neither keeps whole sketches and says so in the source."""
        solved = solved_final_episodes(self.final)
        sketches = None if solved is None else [names for names, _ in solved]
        if sketches is not None and isinstance((self.final or {}).get("solved_calls"), list):
            return sketches, "final.json"
        whole = sketches  # without solved_calls nothing was cut
        eps = [e for e in read_episodes(self.path, modes=("eval",)).episodes if "epoch" in e]
        eps = [e for e in eps if isinstance(e["epoch"], int) and isinstance(e.get("sketch"), list)]
        if not eps:  # no logs kept: final.json's whole sketches, said so
            return ([], "none") if whole is None else (whole, "final.json (whole episodes)")
        last = max(e["epoch"] for e in eps)
        final = [e for e in eps if e["epoch"] == last and e.get("success") is True]
        cut = _solved_calls(self.path, last)
        solved = [e["sketch"][: cut.get(e.get("episode"), len(e["sketch"]))] for e in final]
        return solved, f"mcap epoch {last}"


def cut_at(calls: list, solved_calls: object) -> list:
    """One episode's per-call list (sketch or call_steps) up to and including its solving
    call, when final.json's `solved_calls` entry gives one."""
    ok = isinstance(solved_calls, int) and not isinstance(solved_calls, bool) and solved_calls > 0
    return calls[:solved_calls] if ok else calls


def solved_final_episodes(final: dict | None) -> list[tuple[list[str], list | None]] | None:
    """final.json's solved evaluation episodes as (sketch, call_steps), each cut after its
    solving call where `solved_calls` says; call_steps is None where the record has none
    that fits the sketch (written before it existed). None: no sketches in the record."""
    f = final or {}
    sketches, successes = f.get("sketches"), f.get("successes")
    if not (isinstance(sketches, list) and isinstance(successes, list)):
        return None
    steps, cuts = f.get("call_steps"), f.get("solved_calls")
    steps = steps if isinstance(steps, list) else [None] * len(sketches)
    cuts = cuts if isinstance(cuts, list) else [None] * len(sketches)
    out = []
    for names, ok, st, cut in zip(sketches, successes, steps, cuts, strict=False):
        if ok is not True or not isinstance(names, list):
            continue
        fits = isinstance(st, list) and len(st) == len(names)
        fits = fits and all(isinstance(n, int) and not isinstance(n, bool) for n in st)
        out.append(([str(x) for x in cut_at(names, cut)], cut_at(st, cut) if fits else None))
    return out


def _solved_calls(run: Path, epoch: int) -> dict[int, int]:
    """Per evaluation episode of `epoch`: the calls up to and including the first that
    solved the task (its logged `task_success_any`)."""
    out: dict[int, int] = {}
    for c in read_calls(run, modes=("eval",)):
        ep, call = c.get("episode"), c.get("call")
        solved = c.get("epoch") == epoch and c.get("task_success_any") is True
        if solved and isinstance(ep, int) and isinstance(call, int):
            out[ep] = min(out.get(ep, call + 1), call + 1)
    return out


def _rate(final: dict | None) -> float | None:
    """final.json's success rate, if it is a number in [0, 1]."""
    v = (final or {}).get("success_rate")
    if isinstance(v, int | float) and not isinstance(v, bool) and 0.0 <= v <= 1.0:
        return float(v)
    return None


def _read_json(path: Path) -> tuple[Any, str | None]:
    try:
        return json.loads(path.read_text()), None
    except FileNotFoundError:
        return None, f"{path.name} missing"
    except (OSError, ValueError) as e:
        return None, f"{path.name} unreadable ({e})"


def _read_jsonl(path: Path) -> tuple[list[dict], list[str]]:
    rows: list[dict] = []
    issues: list[str] = []
    try:
        text = path.read_text()
    except FileNotFoundError:
        return rows, []
    except (OSError, UnicodeDecodeError) as e:
        return rows, [f"{path.name} unreadable ({e})"]
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except ValueError:
            issues.append(f"{path.name} line {n} is not JSON (skipped; cut off by a kill?)")
            continue
        if isinstance(row, dict):
            rows.append(row)
        else:
            issues.append(f"{path.name} line {n} is not a JSON object (skipped)")
    return rows, issues


def _fill_from_path(info: dict, path: Path, root: Path) -> None:
    """runs/<name>/<baseline>/seed_<n>/: what the path says, where run.json does not."""
    parsed = rf.parse_run_key(path.relative_to(root).parts)
    if parsed is not None:
        name, baseline, seed = parsed
        info.setdefault("name", name)
        info.setdefault("baseline", baseline)
        info.setdefault("seed", int(seed) if seed.isdigit() else seed)
    info.setdefault("name", path.name)
    info.setdefault("baseline", "?")
    info.setdefault("seed", 0)
    info.setdefault("task", info["name"])


def finite_number(v: object) -> bool:
    """A value a curve can plot: an int or float (not a bool), finite."""
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _usable_metrics(row: dict) -> bool:
    """An evaluation row the curves can use: finite numeric atomic_steps and reward_norm."""
    return finite_number(row.get("atomic_steps")) and finite_number(row.get("reward_norm"))


def load_run(path: Path, root: Path, deep: bool = False) -> Run:
    """One run folder; `deep` salvages every segment to find damage inside closed files."""
    st = rf.folder_state(path)
    run = Run(path, dict(st.info) if st.info is not None else {}, state=st.state)
    if st.state in ("unreadable", "absent", "partial"):
        run.issues.append(f"run.json unreadable ({st.why or 'missing'})")
        run.state = "unknown"
    _fill_from_path(run.info, path, root)
    for key in ("name", "task", "baseline"):
        run.info[key] = str(run.info[key])
    try:
        run.info["seed"] = int(run.info["seed"])
    except (TypeError, ValueError, OverflowError):
        run.issues.append(f"run.json seed {run.info['seed']!r} is not an integer (shown as -1)")
        run.info["seed"] = -1
    rows, bad = _read_jsonl(path / "metrics.jsonl")
    run.issues += bad
    run.metrics = [m for m in rows if _usable_metrics(m)]
    if len(run.metrics) < len(rows):
        run.issues.append(
            f"metrics.jsonl: {len(rows) - len(run.metrics)} row(s) without finite numbers for "
            "atomic_steps and reward_norm (left out of the curves)"
        )
    final, err = _read_json(path / "final.json")
    run.final = final if isinstance(final, dict) else None
    if final is not None and not isinstance(_rate(run.final), float):
        run.issues.append("final.json has no success_rate in [0, 1] (left out of the table)")
        run.final = None

    status = run.info.get("status")
    progress = f"epoch {run.info.get('epoch', '?')}/{run.info.get('total_epochs', '?')}"
    pid = run.info.get("pid")
    if run.state == "failed":
        run.issues.append(f"failed: {run.info.get('error') or 'no error recorded'}")
    elif run.state == "running":
        run.issues.append(f"still running ({progress}, pid {pid})")
    elif run.state == "killed":
        run.issues.append(
            f"killed: run.json says running but pid {pid} is gone ({progress}, last update "
            f"{run.info.get('updated', '?')}); continue it with `maple run ... --resume`"
        )
    elif run.state == "stopped":
        run.issues.append(
            f"stopped at a checkpoint ({progress}); continue it with `maple run ... --resume`"
        )
    elif run.state == "done" and run.final is None:
        run.issues.append(f"done but {err or 'final.json unusable'}")
    elif st.info is not None and run.state == "unknown":
        what = "no status" if status is None else f"unknown status '{status}'"
        run.issues.append(f"{what} in run.json")

    run.segments = segment_paths(path)
    for i, seg in enumerate(run.segments):
        being_written = i == len(run.segments) - 1 and run.state in ("running", "killed")
        if being_written and run.state == "running":
            continue
        if not deep and is_closed(seg):
            continue
        s = salvage(seg, topics=())
        if s.damaged:
            where = "open at the kill" if being_written else "damaged"
            run.issues.append(f"log {where}: {s.summary()}")
    return run


def find_runs(root: Path) -> list[Path]:
    """Every folder under `root` holding a run.json."""
    return sorted(p.parent for p in root.rglob("run.json"))


def load_manifest(root: Path) -> tuple[dict | None, str | None]:
    """The sweep manifest `sweep.json`, if the runs folder has one."""
    path = root / "sweep.json"
    if not path.exists():
        return None, None
    data, err = _read_json(path)
    if err or not isinstance(data, dict) or not isinstance(data.get("grid"), list):
        return None, f"sweep.json unreadable or without a grid ({err or 'bad layout'})"
    return data, None


def load_runs(root: Path, deep: bool = False) -> tuple[list[Run], list[str]]:
    """All runs under `root`, and warnings about the folder as a whole."""
    root = Path(root)
    warnings: list[str] = []
    runs = [load_run(p, root, deep) for p in find_runs(root)]
    if not runs:
        warnings.append(f"no run folders (with a run.json) under {root}")
    return runs, warnings
