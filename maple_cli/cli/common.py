"""What every command shares: exit codes, error lines on stderr, JSON on stdout."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterable
from typing import Any, NoReturn

import typer
from rich.console import Console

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
