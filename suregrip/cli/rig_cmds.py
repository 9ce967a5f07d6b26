"""`labrun rig check`, `record` and `peer`: the devices of a rig."""

from __future__ import annotations

import json
import signal
from pathlib import Path
from typing import Annotated

import typer

from suregrip.cli.app import app
from suregrip.cli.writing import writing
from suregrip.output_paths import output_file

rig_app = typer.Typer(help="Rig files: check that every device answers.", no_args_is_help=True)
app.add_typer(rig_app, name="rig")


@rig_app.command("check")
def rig_check(
    rig: Annotated[Path, typer.Argument(help="Rig file (rigs/*.yaml).")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON (docs/contracts.md §4.6).")] = False,
) -> None:
    """Connect every device of a rig, print who it is and one reading; exit 1 if any does not answer."""
    from suregrip.protocol.loading import load_rig
    from suregrip.runner.rig_check import check_rig

    result = check_rig(load_rig(rig))
    if as_json:
        typer.echo(json.dumps(result, indent=1))
    else:
        from suregrip.report.console import print_rig_check

        print_rig_check(result)
        peers = [d["role"] for d in result["devices"] if d.get("source") == "peer"]
        if peers:
            typer.echo(f"peers (they identify as suregrip-peer): {', '.join(peers)}; runs on this rig are "
                       "source: peer, not measurements")
    failed = [d for d in result["devices"] if not d["ok"]]
    for d in failed:
        typer.echo(f"labrun: {d['role']} ({d['driver']}) failed: {d['error']}", err=True)
    if failed:
        raise typer.Exit(1)


@app.command()
def record(
    rig: Annotated[Path, typer.Argument(help="Rig file whose camera records.")],
    out: Annotated[Path, typer.Argument(help="Recording to write (.db3; .bag also for non-live cameras).")],
    frames: Annotated[int, typer.Option(help="Number of depth frames.")] = 30,
    scene: Annotated[str | None, typer.Option(help="Simulated camera: built-in scene to film (e.g. fig7).")]
    = None,
    seed: Annotated[int, typer.Option(help="Seed of a simulated camera's noise.")] = 0,
) -> None:
    """Capture depth frames from a rig's camera into a RealSense recording (for playback rigs)."""
    from suregrip.protocol.loading import load_rig
    from suregrip.runner.record import record as record_frames

    output_file(out, "OUT", kind="recording", make_folder=False, example_suffix=".db3")
    loaded = load_rig(rig)
    with writing(out, "the recording", "OUT"):
        path, identity = record_frames(loaded, out, frames, seed, scene)
    typer.echo(f"{path}: {frames} frames from {identity}")
    if scene is None and loaded.model.camera.driver == "sim":
        typer.echo("note: no --scene, so the simulated camera filmed a bare wall; give --scene fig7 (or cone60, "
                   "climblab-testfield, ...) for holds", err=True)


@app.command()
def peer(
    names: Annotated[list[str], typer.Argument(help="Peers to start: mark10, imada, imada-zt, dynamixel, "
                                                    "modbus-tcp, modbus-rtu.")],
    folder: Annotated[Path, typer.Option("--dir", help="Folder of the serial peers' port links.")]
    = Path("/tmp/suregrip"),
    tcp_port: Annotated[int, typer.Option(help="Port of the Modbus TCP peer on 127.0.0.1.")] = 5020,
    seed: Annotated[int, typer.Option(help="Seed of the peers' simulated pulls.")] = 0,
) -> None:
    """Start device peers that speak the real protocols, print their ports, serve until Ctrl-C."""
    import time

    from suregrip.sim.peers.launch import start_peers

    def hang_up(signum: int, frame: object) -> None:
        raise typer.Exit(128 + signum)       # the finally below stops the peers and removes their port links

    for sig in (signal.SIGHUP, signal.SIGTERM):
        signal.signal(sig, hang_up)
    running = start_peers(names, folder, tcp_port, seed)
    try:
        for name, _, where in running:
            typer.echo(f"{name}: {where}")
        typer.echo("serving; Ctrl-C stops", err=True)
        while True:
            time.sleep(0.5)
    finally:
        for _, peer_obj, _ in running:
            peer_obj.stop()
