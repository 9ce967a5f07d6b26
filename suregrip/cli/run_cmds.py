"""`labrun run`, `resume`, `import`, `validate` and `schema`: protocols, and the runs made of them."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated

import typer

from suregrip.cli.app import app
from suregrip.cli.writing import writing
from suregrip.errors import InputError
from suregrip.output_paths import output_folder


@app.command("run")
def run_cmd(
    protocol: Annotated[Path, typer.Argument(help="Protocol file (protocols/*.yaml).")],
    rig: Annotated[str | None, typer.Option(help="Rig file (default: $LABRUN_RIG, the protocol's rig:, "
                                                 "rigs/sim.yaml).")] = None,
    yes: Annotated[bool, typer.Option("--yes", help="Confirm every operator prompt (simulated rigs).")] = False,
    seed: Annotated[int | None, typer.Option(help="Seed of the trial order and the simulated world.")] = None,
    out: Annotated[Path, typer.Option(help="Results folder.")] = Path("results"),
    operator: Annotated[str | None, typer.Option(help="Who runs the bench (default: login name).")] = None,
    live: Annotated[bool, typer.Option("--live", help="Serve a read-only live page of the run on 127.0.0.1.")]
    = False,
    live_port: Annotated[int, typer.Option(help="Port of the --live page (0: any free port; the URL is printed).")]
    = 0,
) -> None:
    """Run a protocol on a rig, trial by trial, recording everything (same as `labrun PROTOCOL.yaml`)."""
    from suregrip.protocol.loading import check_protocol_against_rig, load_protocol, load_rig, resolve_rig_path
    from suregrip.runner.run import check_operator, start_run

    loaded = load_protocol(protocol)
    loaded_rig = load_rig(resolve_rig_path(rig, loaded))
    check_protocol_against_rig(loaded, loaded_rig)
    output_folder(out, "--out")
    check_operator(loaded.model, yes)          # before the --live page, and before any run folder
    with _watched(yes, live, live_port) as options:
        result = start_run(loaded, loaded_rig, out, seed, options, operator)
    _report_run(result)


@contextlib.contextmanager
def _watched(yes: bool, live: bool, live_port: int) -> Iterator:
    """Run options with the terminal view (and the --live page) watching; both are closed however the run ends."""
    from rich.console import Console

    from suregrip.report.live_terminal import TerminalView
    from suregrip.runner.run import RunOptions

    probe = Console(stderr=True)
    console = Console(stderr=True) if probe.is_terminal else Console(stderr=True, width=max(probe.width, 120))
    view = TerminalView(console)
    observers: list = [view]
    page = None
    if live:
        if not 0 <= live_port <= 65535:
            raise InputError(f"--live-port {live_port}: give a port between 1 and 65535, or 0 for any free port")
        from suregrip.report.live_page import LivePage

        page = LivePage(port=live_port)
        console.print(f"live view: {page.start()}  (read-only, this machine only)")
        observers.append(page)
    try:
        yield RunOptions(assume_yes=yes, observers=observers, console=console, step_aside=view.step_aside)
    finally:
        view.close()
        if page is not None:
            page.close()


@app.command()
def resume(
    run_dir: Annotated[Path, typer.Argument(help="Run folder results/<protocol>/<run>/ to continue.")],
    yes: Annotated[bool, typer.Option("--yes", help="Confirm every operator prompt (simulated rigs).")] = False,
    force: Annotated[bool, typer.Option("--force", help="Continue although the protocol or rig file changed.")]
    = False,
    retry_failed: Annotated[bool, typer.Option("--retry-failed", help="Run the failed trials again (the journal "
                                                                      "keeps the failed attempts).")] = False,
    live: Annotated[bool, typer.Option("--live", help="Serve a read-only live page of the run on 127.0.0.1.")]
    = False,
    live_port: Annotated[int, typer.Option(help="Port of the --live page (0: any free port).")] = 0,
) -> None:
    """Continue an interrupted run without repeating a finished trial."""
    from suregrip.runner.resume import resume_run

    with _watched(yes, live, live_port) as options:
        options.retry_failed = retry_failed
        result = resume_run(run_dir, options, force)
    _report_run(result)


@app.command("import")
def import_cmd(
    protocol: Annotated[Path, typer.Argument(help="grip_state protocol whose recorded: block names topics, fields "
                                                  "and columns.")],
    index: Annotated[Path, typer.Argument(help="Index CSV: file (relative to the index), case, optional rep.")],
    out: Annotated[Path, typer.Option(help="Results folder.")] = Path("results"),
) -> None:
    """Import grip-state trials recorded elsewhere (CSV, ROS 1 .bag, ROS 2 bag) as a measured run folder."""
    from suregrip.protocol.loading import load_protocol
    from suregrip.protocol.schema import GRIP_CASES
    from suregrip.runner.import_run import check_importable, import_trials
    from suregrip.store.import_index import read_index

    loaded = load_protocol(protocol)
    check_importable(loaded)
    output_folder(out, "--out")
    rows = read_index(index, GRIP_CASES)
    with writing(out, "the imported run", "--out"):
        result = import_trials(loaded, rows, out, index_path=index)
    for row in result.folder.read_trials().itertuples():
        if row.status == "failed":
            typer.echo(f"trial {row.trial} failed: {row.error}", err=True)
    _report_run(result)


def _report_run(result) -> None:
    from suregrip.analysis.summary import run_summary
    from suregrip.report.console import print_frame

    manifest = result.folder.read_manifest()
    if (result.folder.path / "trials.csv").exists() and result.n_ok:
        title, table = run_summary(manifest["procedure"], result.folder.read_trials())
        roles = manifest.get("simulated_roles") or []
        note = (f"SIMULATED {', '.join(roles) or 'rig'}: these values come from the simulated bench, not measured."
                if manifest.get("simulated") else
                "PEER rig: these values come from protocol peers (labrun peer), not from instruments."
                if manifest.get("source") == "peer" else None)
        print_frame(title, table, note)
    typer.echo(f"{result.folder.path}: {result.status}, {result.n_ok} ok, {result.n_failed} failed "
               f"of {result.n_total} trials")
    if result.message:
        typer.echo(result.message, err=True)
    if result.n_failed or result.status != "complete":
        raise typer.Exit(1)


@app.command()
def validate(
    protocol: Annotated[Path, typer.Argument(help="Protocol file to check.")],
    rig: Annotated[str | None, typer.Option(help="Rig file to check it against.")] = None,
) -> None:
    """Check a protocol and its rig; run nothing."""
    from suregrip.devices.depth_files import made_by_simulator
    from suregrip.protocol.loading import check_protocol_against_rig, load_protocol, load_rig, resolve_rig_path

    loaded = load_protocol(protocol)
    loaded_rig = load_rig(resolve_rig_path(rig, loaded))
    check_protocol_against_rig(loaded, loaded_rig)
    n = loaded.model.n_trials()
    kind = loaded.model.procedure.kind
    sim_roles = loaded_rig.model.simulated_roles(kind, loaded.model.procedure)
    if ("camera" in loaded_rig.model.used_roles(kind, loaded.model.procedure) and "camera" not in sim_roles
            and any(made_by_simulator(f) for f in loaded_rig.playback_files)):
        sim_roles.append("camera (replays frames SureGrip's simulator rendered)")
    # the runner (pandas, numpy) only once the protocol is known to be sound: a design too large to list is
    # refused above within a small memory limit (test_a_ten_billion_trial_design_is_counted_not_built)
    from suregrip.runner.run import peer_roles

    peers = [r for r in peer_roles(loaded_rig, loaded.model.procedure) if r not in sim_roles]
    parts = [f"simulated {', '.join(sim_roles)}"] * bool(sim_roles) + [f"peer {', '.join(peers)}"] * bool(peers)
    typer.echo(f"{protocol}: ok, {kind}, {n} trials on rig {loaded_rig.model.name} "
               f"({'; '.join(parts) if parts else 'hardware'})")


@app.command()
def schema(
    which: Annotated[str, typer.Argument(help="'protocol' or 'rig' (default: both).")] = "both",
) -> None:
    """Print the JSON Schema of protocol and rig files (for editor completion)."""
    from suregrip.errors import InputError
    from suregrip.protocol.loading import protocol_schema, rig_schema

    if which == "protocol":
        out = protocol_schema()
    elif which == "rig":
        out = rig_schema()
    elif which == "both":
        out = {"protocol": protocol_schema(), "rig": rig_schema()}
    else:
        raise InputError(f"schema {which!r}: choose 'protocol', 'rig' or 'both'")
    typer.echo(json.dumps(out, indent=1))
