"""`maple validate`, `maple spec show` and `maple primitives`: looking at specs."""

from __future__ import annotations

from pathlib import Path

import typer
import yaml
from rich.table import Table

from maple_cli.cli.common import BAD_INPUT, check_spec_file, emit_json, fail, load_checked, stdout
from maple_cli.control import atomic_entries
from maple_cli.spec.errors import SpecError
from maple_cli.spec.loader import PRIMITIVES_DIR, load_library, load_primitive, primitive_path


def validate(
    paths: list[Path] = typer.Argument(..., help="Spec, primitive, baselines or budgets files."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON document."),
) -> None:
    """Validate YAML files: one line per file, OK or FILE:LINE:COL: field: message."""
    results = []
    for path in paths:
        try:
            kind = check_spec_file(path)
            results.append({"file": str(path), "ok": True, "kind": kind, "errors": []})
        except SpecError as exc:
            results.append({"file": str(path), "ok": False, "kind": None, "errors": exc.errors})
    if as_json:
        emit_json({"ok": all(r["ok"] for r in results), "files": results})
    else:
        for r in results:
            if r["ok"]:
                typer.echo(f"{r['file']}: OK ({r['kind']})")
            else:
                for line in r["errors"]:
                    typer.echo(line)
    if not all(r["ok"] for r in results):
        raise typer.Exit(BAD_INPUT)


def spec_show(
    spec: Path = typer.Argument(..., help="A task spec, e.g. specs/lift.yaml."),
    baseline: str = typer.Option("maple", "--baseline", "-b", help="Baseline from baselines.yaml."),
    budget: str = typer.Option(
        "quick", "--budget", help="smoke | quick | cpu | paper (budgets.yaml); quick, as maple run."
    ),
    sets: list[str] = typer.Option([], "--set", help="Override: dotted.key=VALUE (repeatable)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of YAML."),
) -> None:
    """Print the fully resolved spec (inheritance, baseline, budget and --set applied)."""
    try:
        resolved = load_checked(spec, baseline=baseline, budget=budget, overrides=sets)
    except SpecError as exc:
        fail(exc.errors)
    data = resolved.model_dump(mode="json")
    if as_json:
        emit_json(data)
    else:
        typer.echo(yaml.safe_dump(data, sort_keys=False, default_flow_style=None), nl=False)


def primitives(
    spec: Path | None = typer.Option(None, "--spec", help="Show this spec's library."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON document."),
) -> None:
    """The primitive library: name, parameters, padded dimension, step cap, affordance."""
    try:
        if spec is not None:
            resolved = load_checked(spec)
            prims = load_library(resolved)
            atomic_dim = len(atomic_entries(resolved.task.controller, resolved.task.gripper))
            files = [primitive_path(p.name, resolved.library.dirs) for p in prims]
        else:
            files = sorted(PRIMITIVES_DIR.glob("*.yaml"))
            prims = [load_primitive(f) for f in files]
            atomic_dim = 5
    except SpecError as exc:
        fail(exc.errors)
    padded = max([p.dim(atomic_dim) for p in prims] + [1])
    rows = [
        {
            "name": p.name,
            "params": [
                f"{q.name}:{q.kind}" + (f"({q.bounds})" if q.bounds else "") for q in p.params
            ],
            "dim": p.dim(atomic_dim),
            "padded_dim": padded,
            "step_cap": p.step_cap,
            "affordance": p.affordance,
            "file": _short(f),
        }
        for p, f in zip(prims, files, strict=True)
    ]
    if as_json:
        emit_json({"atomic_dim": atomic_dim, "padded_dim": padded, "primitives": rows})
        return
    table = Table(title=f"primitives (padded dimension {padded})")
    for col in ("name", "parameters", "dim", "step cap", "affordance", "file"):
        table.add_column(col)
    for r in rows:
        table.add_row(
            r["name"],
            ", ".join(r["params"]) or "-",
            str(r["dim"]),
            str(r["step_cap"]),
            r["affordance"] or "none (1)",
            r["file"],
        )
    stdout.print(table)


def _short(path: Path) -> str:
    """A path relative to the working directory when it lies below it."""
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def register(app: typer.Typer) -> None:
    """Add validate, spec show and primitives to the app."""
    app.command("validate")(validate)
    spec_app = typer.Typer(help="Look at resolved specs.", no_args_is_help=True)
    spec_app.command("show")(spec_show)
    app.add_typer(spec_app, name="spec")
    app.command("primitives")(primitives)
