"""The `maple` command line: thin Typer commands over the engine.

Each area registers its commands from its own module (spec, rollout, run, report, sweep), so
the engine never imports this package and the modules can grow independently.
"""

from __future__ import annotations

import sys

import typer

try:  # typer >= 0.2x carries its own copy of click
    from typer._click.exceptions import NoArgsIsHelpError, UsageError
except ImportError:  # pragma: no cover - older typer on the click package
    from click.exceptions import NoArgsIsHelpError, UsageError

from maple_cli.cli import report, rollout, run, specs, sweep
from maple_cli.cli.common import BAD_INPUT

app = typer.Typer(
    name="maple",
    help="MAPLE: reinforcement learning with behavior primitives on robosuite.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

for module in (specs, rollout, run, report, sweep):
    module.register(app)


def main() -> None:
    """Console-script entry point. Usage errors (a bad option value, an unknown option) are
    one line on stderr, exit 2, like every other bad input; --help is unchanged."""
    try:
        code = app(standalone_mode=False, prog_name="maple")
    except NoArgsIsHelpError:  # `maple`, `maple spec`: typer printed the help; exit 2
        sys.exit(BAD_INPUT)
    except UsageError as e:
        where = e.ctx.command_path if e.ctx is not None else "maple"
        typer.echo(f"error: {e.format_message()} (see `{where} --help`)", err=True)
        sys.exit(BAD_INPUT)
    except typer.Abort:
        sys.exit(130)
    sys.exit(code if isinstance(code, int) else 0)
