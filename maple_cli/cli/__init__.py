"""The `maple` command line: thin Typer commands over the engine.

Each area registers its commands from its own module (spec, rollout, run, report, sweep), so
the engine never imports this package and the modules can grow independently.
"""

from __future__ import annotations

import typer

from maple_cli.cli import report, rollout, run, specs, sweep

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
    """Console-script entry point."""
    app()
