"""The `labrun` Typer application; the command modules beside it add their commands to it."""

from __future__ import annotations

from typing import Annotated

import typer

from suregrip import __version__

app = typer.Typer(
    name="labrun", add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
    help="SureGrip Lab: run gripper experiments, detect handholds, regenerate the papers' tables. "
         "Commands, JSON outputs, run folders and columns: docs/contracts.md.",
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"labrun {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")]
    = False,
) -> None:
    """SureGrip Lab command line."""
