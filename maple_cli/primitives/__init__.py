"""Behavior primitives: the interpreter of the YAML phase programs in primitives/."""

from maple_cli.primitives.interpreter import (
    BindError,
    ProgramRun,
    bind,
    check_primitive,
    reached_point,
)

__all__ = ["BindError", "ProgramRun", "bind", "check_primitive", "reached_point"]
