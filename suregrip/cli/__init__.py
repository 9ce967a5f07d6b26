"""`labrun`: the command line. Every SureGripError becomes one line on stderr and exit code 2.

The commands live in the modules beside this one (perception, runs, reports, rigs), all on one Typer app."""

from __future__ import annotations

import signal

# Ctrl-C must always reach labrun, even when started from a shell that ignores SIGINT (background
# jobs); set before the heavy imports below so an early Ctrl-C is not lost either.
signal.signal(signal.SIGINT, signal.default_int_handler)

import sys

import typer

from suregrip.cli.app import app
from suregrip.cli.writing import named_stdout, output_failure
from suregrip.errors import SureGripError

# the modules add their commands to `app`; the order they are imported in is the order of `labrun --help`
import suregrip.cli.run_cmds  # noqa: F401, I001  # isort: skip
import suregrip.cli.perception_cmds  # noqa: F401  # isort: skip
import suregrip.cli.report_cmds  # noqa: F401  # isort: skip
import suregrip.cli.rig_cmds  # noqa: F401  # isort: skip

COMMANDS = {"detect", "render", "run", "resume", "validate", "schema", "report", "derive", "rig", "record", "peer",
            "import", "map", "runs", "note", "exclude"}


def main(argv: list[str] | None = None) -> int:
    """Console entry point: one line per problem, never a traceback."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args and not args[0].startswith("-") and args[0] not in COMMANDS and args[0].endswith((".yaml", ".yml")):
        args.insert(0, "run")            # `labrun PROTOCOL.yaml` is `labrun run PROTOCOL.yaml`
    try:
        with named_stdout():
            code = app(args=args, prog_name="labrun", standalone_mode=False)
        if isinstance(code, int) and code:
            if code == 130:          # typer turns a Ctrl-C outside the run loop into exit code 130
                typer.echo("labrun: interrupted", err=True)
            return code
    except SureGripError as exc:
        typer.echo(f"labrun: error: {exc}", err=True)
        return 130 if type(exc).__name__ == "RunInterrupted" else 2
    except typer.Exit as exc:
        return exc.exit_code
    except (typer.Abort, KeyboardInterrupt):
        typer.echo("labrun: interrupted", err=True)
        return 130
    except OSError as exc:           # a write no command's `writing` block names: standard output, a full disk
        line = output_failure(exc)
        if line is None:
            raise
        typer.echo(f"labrun: error: {line}", err=True)
        return 2
    except Exception as exc:  # a usage error from the argument parser (typer's vendored click)
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
            if not exc.format_message():     # `labrun` (or `labrun rig`) alone: the help is printed already
                return 2
            typer.echo(f"labrun: error: {exc.format_message()} (see labrun --help)", err=True)
            return 2
        raise
    return 0


def run() -> None:
    sys.exit(main())


if __name__ == "__main__":
    run()
