"""Errors shared by every layer that reads user input: where a value was written (`Mark`)
and the error that carries one-line, located messages (`SpecError`).

They live here, in the package that owns the spec, so that envs, plans and the CLI import
them without importing the loader.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Mark:
    """Where a value was written: FILE:LINE:COL (1-based), or a label such as `--set k=v`
    when line is 0."""

    file: str
    line: int
    col: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}" if self.line else self.file


class SpecError(Exception):
    """Bad input in a spec, a primitive, a plan or an override.

    `errors` holds one message per problem, each a single line (a message that arrives with
    line breaks, say from a key that contains one, is joined with spaces), so that the CLI
    can print them as they are.
    """

    def __init__(self, errors: Sequence[str]):
        self.errors = [" ".join(str(e).splitlines()) for e in errors]
        super().__init__("\n".join(self.errors))
