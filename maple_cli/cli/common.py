"""What every command shares: exit codes, error lines on stderr, JSON on stdout."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import typer
from rich.console import Console

from maple_cli.spec.errors import SpecError

if TYPE_CHECKING:
    from maple_cli.spec.schema import ExperimentSpec

OK, RUNTIME_ERROR, BAD_INPUT = 0, 1, 2
"""Exit codes of every command."""

stderr = Console(stderr=True, highlight=False)
stdout = Console(highlight=False)


def fail(lines: Iterable[str], code: int = BAD_INPUT) -> NoReturn:
    """Print one-line errors on stderr and exit (2: bad input, 1: runtime failure)."""
    for line in lines:
        typer.echo(f"error: {line}", err=True)
    raise typer.Exit(code)


def emit_json(document: Any) -> None:
    """Print one JSON document on stdout (the only thing --json writes there)."""
    sys.stdout.write(json.dumps(document, indent=2, default=str) + "\n")
    sys.stdout.flush()


MAX_SEED = 2**32 - 1
"""The largest seed a run takes (numpy and torch seed with 32 bits)."""


def check_task(path: Path) -> None:
    """The task a spec names must exist (cheap: no simulation is built). Keypoint objects
    are checked later, when `maple run`/`rollout` builds the task, before writing anything."""
    from maple_cli.envs.factory import task_class
    from maple_cli.spec.loader import load_spec, locate_errors, resolve_spec

    spec = load_spec(path)
    try:
        task_class(spec)
    except SpecError as exc:
        raise SpecError(locate_errors(exc.errors, resolve_spec(path))) from None
    except Exception as e:  # the task's own module is broken (a syntax error, a bad import)
        error = f"task.module: importing '{spec.task.module}' raised {type(e).__name__}: {e}"
        raise SpecError(locate_errors([error], resolve_spec(path))) from None


def check_spec_file(path: Path) -> str:
    """What `maple validate PATH` checks: the file as written (with the files it extends and
    its baselines file), its kind and, for a task spec, its task. Returns the kind."""
    from maple_cli.spec.loader import validate_file

    kind = validate_file(path)
    if kind == "spec":
        check_task(path)
    return kind


def load_checked(
    path: Path, baseline: str = "maple", budget: str | None = None, overrides: Sequence[str] = ()
) -> ExperimentSpec:
    """The spec a command runs, by the one rule every command follows: the file must pass
    `maple validate` as written (a budget or baseline that replaces a bad value does not make
    the file good), and the merged spec (baseline, budget, --set) must validate too.
    Raises SpecError (one located line per problem)."""
    from maple_cli.spec.loader import load_spec

    kind = check_spec_file(path)
    if kind not in ("spec", "defaults"):  # `defaults`: load_spec says it is not runnable
        raise SpecError(
            [f"{path}:1:1: (file): a {kind} file, not a task spec; give one like specs/lift.yaml"]
        )
    return load_spec(path, baseline=baseline, budget=budget, overrides=overrides)


def check_output_folder(option: str, root: Path, folder: Path | None = None) -> str | None:
    """Why `folder` (below `root`, the value of `option`) cannot be created, or None: a
    file where a folder must be, or an existing folder that cannot be written."""
    target = folder if folder is not None else root
    for p in (target, *target.parents):
        if p.exists():
            if p.is_dir():
                pass
            elif p == root:
                return f"{option} {root}: is a file; give a folder"
            elif p in root.parents:
                return f"{option} {root}: {p} is a file; give a folder"
            else:
                return f"{option} {root}: {p} is a file where a folder goes; move it"
            if not os.access(p, os.W_OK | os.X_OK):
                return f"{option} {root}: {p} is not writable; give a folder you can write"
            return None
    return None


def require_output_folder(option: str, root: Path, *folders: Path) -> None:
    """Exit 2 (one line per problem) if `root` or a folder below it cannot be created."""
    problems = {check_output_folder(option, root, f) for f in folders or (root,)} - {None}
    if problems:
        fail(sorted(problems))
