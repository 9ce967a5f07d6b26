"""`labrun`: the command line. Every SureGripError becomes one line on stderr and exit code 2."""

from __future__ import annotations

import signal

# Ctrl-C must always reach labrun, even when started from a shell that ignores SIGINT (background
# jobs); set before the heavy imports below so an early Ctrl-C is not lost either.
signal.signal(signal.SIGINT, signal.default_int_handler)

import contextlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated

import typer

from suregrip import __version__
from suregrip.errors import InputError, SureGripError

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


@app.command()
def detect(
    path: Annotated[Path, typer.Argument(help="Depth image (.npy uint16, 16-bit .png), recording (.bag, .db3), "
                                              "terrain map (.npy with a heightmap sidecar) or point cloud "
                                              "(.pcd, .ply).")],
    gripper: Annotated[Path | None, typer.Option(help="Gripper definition YAML (default: the PSG-10).")] = None,
    intrinsics: Annotated[str | None, typer.Option(help="fx,fy,ppx,ppy in pixels (overrides the sidecar).")] = None,
    depth_units: Annotated[float | None, typer.Option(help="Metres per depth count (RealSense: 0.001).")] = None,
    frame: Annotated[int | None, typer.Option(help="Frame index in a recording or .npy stack.")] = None,
    pose: Annotated[Path | None, typer.Option(help="Camera (or cloud) pose JSON {position_mm, rotation}, "
                                                   "to the world whose z = 0 is the wall.")]
    = None,
    wall: Annotated[str, typer.Option(help="Wall estimate: 'auto' (the pose's wall map for an oblique posed "
                                           "camera; else mode on a flat board, else local), 'pose', 'mode' "
                                           "(paper), 'local' (natural terrain) or 'plane' (tilted camera).")]
    = "auto",
    margin_mm: Annotated[float, typer.Option(help="Mask margin in front of the wall, mm (0 = paper eq. 5).")] = 4.0,
    theta_min_deg: Annotated[float, typer.Option(help="Minimum contact slope θ_s,min, degrees.")] = 60.0,
    gr_min: Annotated[float, typer.Option("--gr-min", help="Minimum grasp rating GR.")] = 0.4,
    fu_min: Annotated[int, typer.Option("--fu-min", help="Minimum qualifying upper fingers f_u.")] = 2,
    table: Annotated[bool, typer.Option("--table", help="Print a readable table instead of JSON.")] = False,
    overlay: Annotated[Path | None, typer.Option(help="Write the handholds, ids and finger contacts drawn on "
                                                      "the image detection ran on (frame or wall map), PNG.")]
    = None,
    debug_dir: Annotated[Path | None, typer.Option(help="Write each stage's image (input, observed mask, local "
                                                        "wall, candidates, overlay) into this folder.")]
    = None,
) -> None:
    """Find handholds in one depth frame or point cloud and rate each for the gripper (JSON on stdout)."""
    from suregrip.gripper.metrics import Thresholds
    from suregrip.perception.handholds import DetectParams
    from suregrip.protocol.loading import load_gripper

    model = load_gripper(gripper)
    params = DetectParams(wall=wall, margin_mm=margin_mm)  # type: ignore[arg-type]
    thresholds = Thresholds(theta_min_deg, gr_min, fu_min)
    det = _detect_input(path, model, params, thresholds, intrinsics, depth_units, frame, pose)
    if overlay is not None or debug_dir is not None:
        from suregrip.report.overlay import overlay_bgr, write_png, write_stages

        if overlay is not None:
            write_png(overlay, overlay_bgr(det))
        if debug_dir is not None:
            write_stages(det, debug_dir)
    result = det.to_json(model)
    near = _slopes_to_two_decimals(det, result, theta_min_deg)
    if table:
        from suregrip.report.console import print_detection

        print_detection(result, path, thresholds)
        if near:
            typer.echo(f"below θ_s,min = {theta_min_deg:g}° although shown rounded to it: {'; '.join(near)}")
    else:
        typer.echo(json.dumps(result, indent=1))


def _slopes_to_two_decimals(det, result: dict, theta_min_deg: float) -> list[str]:
    """Give each contact slope in `result` two decimals; name the observed contacts that fall short of
    θ_s,min by less than the table's whole-degree rounding shows ("handhold 1 f3 59.96°")."""
    import numpy as np

    near = []
    for h, out in zip(det.handholds, result["handholds"], strict=True):
        for k, finger in enumerate(out["fingers"]):
            slope = float(h.fit.slope_deg[k])
            if finger["slope_deg"] is None or not np.isfinite(slope):
                continue
            finger["slope_deg"] = round(slope, 2)
            if finger["observed"] and not finger["qualifies"] and round(slope) >= theta_min_deg > slope:
                near.append(f"handhold {out['id']} f{finger['finger']} {slope:.2f}°")
    return near


def _detect_input(path: Path, model, params, thresholds, intrinsics: str | None, depth_units: float | None,
                  frame: int | None, pose: Path | None):
    """labrun detect's input, read and detected: a point cloud, else a depth frame, recording or map."""
    from suregrip.devices.cloud_files import CLOUD_SUFFIXES, load_cloud_mm
    from suregrip.devices.depth_files import load_depth, load_pose_file, parse_intrinsics_flag
    from suregrip.errors import InputError
    from suregrip.gripper.evaluate import detect as run_detect
    from suregrip.gripper.evaluate import detect_cloud

    if path.suffix.lower() in CLOUD_SUFFIXES:
        given = [name for name, value in (("--intrinsics", intrinsics), ("--depth-units", depth_units),
                                          ("--frame", frame)) if value is not None]
        if given:
            raise InputError(f"{path}: is a point cloud; {', '.join(given)} do not apply to it (give --pose for "
                             "its wall, or none for a RANSAC plane)")
        cloud_pose = load_pose_file(pose) if pose is not None else None
        return detect_cloud(load_cloud_mm(path), model, params, thresholds, cloud_pose)
    flags = parse_intrinsics_flag(intrinsics) if intrinsics is not None else None
    image = load_depth(path, flags, depth_units, frame, pose)
    return run_detect(image.depth, image.intr, model, params, thresholds, image.pose)


@app.command()
def render(
    scene: Annotated[str, typer.Argument(help="Built-in scene: cone50, cone60, cone70, fig7, climblab-boulder, "
                                              "climblab-testfield.")],
    out: Annotated[Path, typer.Argument(help="Output depth image (.npy or .png); a sidecar OUT.json is written.")],
    distance_mm: Annotated[float, typer.Option(help="Camera distance from the wall, mm.")] = 450.0,
    seed: Annotated[int, typer.Option(help="Seed of the sensor noise.")] = 0,
    clean: Annotated[bool, typer.Option("--clean", help="No sensor noise or holes (still 1 mm quantised).")] = False,
) -> None:
    """Render a simulated D435i depth frame of a built-in scene, with ground truth beside it."""
    from suregrip.devices.depth_files import save_depth
    from suregrip.errors import InputError
    from suregrip.sim.noise import D435iNoise
    from suregrip.sim.scenes import BUILTIN

    if scene not in BUILTIN:
        raise InputError(f"scene {scene!r} is not built in; choose one of {', '.join(BUILTIN)}")
    if not 150 <= distance_mm <= 5000:
        raise InputError(f"--distance-mm {distance_mm}: give a camera distance between 150 and 5000 mm")
    rendered = BUILTIN[scene](distance_mm)
    depth = rendered.frame(None if clean else D435iNoise(), seed)
    truth = dict(rendered.truth, seed=seed, noise=not clean, simulated=True)
    save_depth(out, depth, rendered.intr, rendered.pose, {"truth": truth})
    typer.echo(str(out))


@app.command("map")
def map_cmd(
    frames: Annotated[list[Path] | None, typer.Argument(help="Depth frames (.npy, 16-bit .png) with intrinsics "
                                                             "sidecars; default: the frames the poses file lists.")]
    = None,
    poses: Annotated[Path | None, typer.Option(help="Poses JSON [{file, position_mm, rotation}] (camera-to-world, "
                                                    "docs/contracts.md §4.7); default: each frame's sidecar "
                                                    "camera_pose.")]
    = None,
    out: Annotated[Path, typer.Option(help="Terrain map to write (MAP.npy, with MAP.npy.json and MAP.views.npy).")]
    = Path("map.npy"),
    cell_mm: Annotated[float, typer.Option(help="Cell size of the map, mm.")] = 1.0,
    bounds: Annotated[str | None, typer.Option(help="x_min,x_max,y_min,y_max of the map in world mm "
                                                    "(default: all the views see).")] = None,
) -> None:
    """Fuse hand-eye depth frames and their camera poses into one world terrain map (relief, views per cell)."""
    from suregrip.devices.terrain_files import load_views, save_map
    from suregrip.errors import InputError
    from suregrip.perception.terrain_map import fuse_views

    if not (cell_mm > 0 and cell_mm <= 50):
        raise InputError(f"--cell-mm {cell_mm}: give a cell size between 0 and 50 mm")
    bounds_mm = None
    if bounds is not None:
        try:
            bounds_mm = tuple(float(v) for v in bounds.split(","))
        except ValueError:
            bounds_mm = ()
        if len(bounds_mm) != 4 or not (bounds_mm[0] < bounds_mm[1] and bounds_mm[2] < bounds_mm[3]):
            raise InputError(f"--bounds {bounds!r}: give x_min,x_max,y_min,y_max in mm with min < max")
    views = load_views(frames, poses)
    tmap = fuse_views(views, cell_mm, bounds_mm)
    s = tmap.summary()
    if len(views) > 1 and s["cells_multi_view"] == 0:
        raise InputError(f"the {len(views)} frames do not overlap: no map cell is seen by two of them; check the "
                         "poses (camera-to-world, mm) and the frames")
    save_map(out, tmap)
    typer.echo(f"{out}: {s['cols']}x{s['rows']} cells of {s['cell_mm']:g} mm from {len(views)} frames; "
               f"{s['cells_seen']} cells seen ({s['cells_multi_view']} by 2+ views), views per seen cell mean "
               f"{s['views_mean']:g} max {s['views_max']}; {s['cells_filled']} gap-filled, {s['cells_unseen']} unseen")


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
    from suregrip.runner.run import start_run

    loaded = load_protocol(protocol)
    loaded_rig = load_rig(resolve_rig_path(rig, loaded))
    check_protocol_against_rig(loaded, loaded_rig)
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
    from suregrip.store.recorded_trials import read_index

    loaded = load_protocol(protocol)
    check_importable(loaded)
    rows = read_index(index, GRIP_CASES)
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
    from suregrip.protocol.loading import check_protocol_against_rig, load_protocol, load_rig, resolve_rig_path

    loaded = load_protocol(protocol)
    loaded_rig = load_rig(resolve_rig_path(rig, loaded))
    check_protocol_against_rig(loaded, loaded_rig)
    n = loaded.model.n_trials()
    kind = loaded.model.procedure.kind
    sim_roles = loaded_rig.model.simulated_roles(kind, loaded.model.procedure)
    typer.echo(f"{protocol}: ok, {kind}, {n} trials on rig {loaded_rig.model.name} "
               f"({'simulated ' + ', '.join(sim_roles) if sim_roles else 'hardware'})")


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


def _load_for_analysis(results: list[Path], exclude: list[Path] | None):
    """Run folders found under `results`, with the runs given by --exclude marked as left out."""
    from suregrip.errors import InputError
    from suregrip.store.reading import load_runs

    runs = load_runs(results)
    for ex in exclude or []:
        target = Path(ex).resolve()
        hit = [r for r in runs if Path(r.path).resolve() == target]
        if not hit:
            raise InputError(f"--exclude {ex}: not one of the run folders given (give a run folder's path)")
        for r in hit:
            r.excluded = r.excluded or "--exclude on the command line"
    return runs


@app.command()
def report(
    results: Annotated[list[Path], typer.Argument(help="Run folders, or folders of them (e.g. results/).")],
    out: Annotated[Path | None, typer.Option(help="Report folder (default: reports/<first result's name>).")]
    = None,
    format: Annotated[str, typer.Option("--format", help="Comma list of html, pdf, tex.")] = "html,pdf,tex",
    compare: Annotated[Path | None, typer.Option(help="Published or earlier results to show beside these.")]
    = None,
    safety_factor: Annotated[float | None, typer.Option(help="Override the protocols' safety factor.")] = None,
    pool: Annotated[bool, typer.Option("--pool", help="Pool runs of different sources (measured, peer, "
                                       "simulated) in one report instead of one report per source.")] = False,
    exclude: Annotated[list[Path] | None, typer.Option("--exclude", help="Leave this run folder out "
                                                       "(repeatable).")] = None,
) -> None:
    """Regenerate Tables I-IV, the thresholds and the figures from run folders (HTML, PDF, LaTeX)."""
    from suregrip.analysis.analyse import analyse, by_kind
    from suregrip.errors import InputError
    from suregrip.report.writer import write_report
    from suregrip.store.reading import load_runs

    formats = {f.strip().lower() for f in format.split(",") if f.strip()}
    unknown = formats - {"html", "pdf", "tex"}
    if unknown or not formats:
        raise InputError(f"--format {format!r}: choose from html, pdf, tex (comma separated)")
    runs = _load_for_analysis(results, exclude)
    other = analyse(load_runs([compare])) if compare is not None else None
    target = out or Path("reports") / (results[0].resolve().name or "report")
    kept = [r for r in runs if r.excluded is None and r.source != "published"] or runs
    groups = by_kind(kept)
    if pool or len(groups) <= 1:
        jobs = [(target, runs)]
    else:
        typer.echo(f"runs of {len(groups)} sources ({', '.join(groups)}): one report each (--pool pools them)",
                   err=True)
        jobs = [(target / kind, group + [r for r in runs if r.excluded is not None and r.kind == kind])
                for kind, group in groups.items()]
    for folder, group in jobs:
        result = analyse(group, safety_factor, pool=pool)
        written = write_report(result, folder, formats, other)
        for kind, path in written.items():
            paths = path if isinstance(path, list) else [path]
            typer.echo(f"{kind}: {paths[0] if len(paths) == 1 else f'{len(paths)} files in {paths[0].parent}'}")
        _notes(result)


@app.command()
def derive(
    results: Annotated[list[Path], typer.Argument(help="Run folders, or folders of them.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the thresholds as JSON (docs/contracts.md §4.5).")]
    = False,
    safety_factor: Annotated[float | None, typer.Option(help="Override the protocols' safety factor.")] = None,
    pool: Annotated[bool, typer.Option("--pool", help="Pool runs of different sources (measured, peer, "
                                       "simulated).")] = False,
    exclude: Annotated[list[Path] | None, typer.Option("--exclude", help="Leave this run folder out "
                                                       "(repeatable).")] = None,
) -> None:
    """Print the thresholds re-derived from the data: F_p,min, θ_s,min, GR_min, f_u,min, W_th."""
    from suregrip.analysis.analyse import analyse, derive_json

    result = analyse(_load_for_analysis(results, exclude), safety_factor, pool=pool)
    values = derive_json(result)
    if as_json:
        typer.echo(json.dumps(values, indent=1))
    else:
        for line in result.incomplete:
            typer.echo(f"WARNING: {line}")
        for key, th in result.thresholds.items():
            value = ("not determined" if th.undetermined else "no data") if th.value is None else f"{th.value:g}"
            extra = f"  (published {th.published:g})" if th.published is not None else ""
            typer.echo(f"{key:24s} {value:>10s}{extra}   {th.rule}")
            if th.note:
                typer.echo(f"{'':24s} note: {th.note}")
    _notes(result, warn=as_json)


def _notes(result, warn: bool = True) -> None:
    """What the analysis found, on stderr: incomplete runs first (as warnings), then the rest as notes."""
    for line in result.incomplete if warn else []:
        typer.echo(f"warning: {line}", err=True)
    for line in result.pooling + result.excluded + [m for m in result.messages if m not in result.incomplete]:
        typer.echo(f"note: {line}", err=True)


@app.command()
def runs(
    dirs: Annotated[list[Path] | None, typer.Argument(help="Folders of run folders (default: results/).")] = None,
    protocol: Annotated[str | None, typer.Option(help="Only runs of this protocol.")] = None,
    operator: Annotated[str | None, typer.Option(help="Only runs by this operator.")] = None,
    rig: Annotated[str | None, typer.Option(help="Only runs on this rig (its name).")] = None,
    status: Annotated[str | None, typer.Option(help="running, complete or aborted.")] = None,
    source: Annotated[str | None, typer.Option(help="measured, peer, simulated or published.")] = None,
    since: Annotated[str | None, typer.Option(help="Only runs started on or after YYYY-MM-DD.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the rows as a JSON list.")] = False,
    sql: Annotated[str | None, typer.Option("--sql", help="An SQL query over the views runs, manifests, trials, "
                                            "journal_marks and samples (docs/contracts.md).")] = None,
) -> None:
    """List every run folder (protocol, rig, source, status, trials ok/failed, start, operator, notes)."""
    from suregrip.store.catalogue import COLUMNS, list_runs, open_catalogue, query

    roots = dirs or [Path("results")]
    cat = open_catalogue(roots, with_samples=bool(sql and "samples" in sql.lower()))
    try:
        if sql is not None:
            rows = query(cat, sql)
            columns = list(rows[0]) if rows else []
        else:
            rows = list_runs(cat, since=since, protocol=protocol, operator=operator, rig=rig, status=status,
                             source=source)
            columns = list(COLUMNS)
    finally:
        cat.close()
    if as_json:
        typer.echo(json.dumps(rows, indent=1, default=str))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(show_lines=False, header_style="bold")
    for c in columns:
        table.add_column(c, overflow="fold")
    for r in rows:
        table.add_row(*("" if r.get(c) is None else str(r.get(c)) for c in columns))
    Console(width=200).print(table)
    typer.echo(f"{len(rows)} row(s)", err=True)


@app.command()
def note(
    run: Annotated[Path, typer.Argument(help="A run folder (results/<protocol>/<run>/).")],
    text: Annotated[str, typer.Argument(help="The note.")],
    trial: Annotated[int | None, typer.Option(help="The trial it is about (default: the run).")] = None,
) -> None:
    """Append a note on a run or one of its trials to its journal (shown by labrun runs and the report)."""
    from suregrip.store.marks import add_note

    add_note(run, text, trial)
    typer.echo(f"noted on {run}" + (f" trial {trial}" if trial is not None else ""))


@app.command()
def exclude(
    run: Annotated[Path, typer.Argument(help="A run folder (results/<protocol>/<run>/).")],
    reason: Annotated[str, typer.Option(help="Why it is left out (printed beside it in the report).")] = "",
    trial: Annotated[int | None, typer.Option(help="The trial to leave out (default: the whole run).")] = None,
    include: Annotated[bool, typer.Option("--include", help="Take an earlier exclusion back.")] = False,
) -> None:
    """Leave a trial (or the whole run) out of labrun report and derive, with a reason, via the journal."""
    from suregrip.store.marks import add_exclusion

    add_exclusion(run, reason, trial, include)
    what = f"trial {trial} of {run}" if trial is not None else str(run)
    typer.echo(f"{'included again' if include else 'excluded'}: {what}")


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

    path, identity = record_frames(load_rig(rig), out, frames, seed, scene)
    typer.echo(f"{path}: {frames} frames from {identity}")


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


COMMANDS = {"detect", "render", "run", "resume", "validate", "schema", "report", "derive", "rig", "record", "peer",
            "import", "map"}


def main(argv: list[str] | None = None) -> int:
    """Console entry point: one line per problem, never a traceback."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args and not args[0].startswith("-") and args[0] not in COMMANDS and args[0].endswith((".yaml", ".yml")):
        args.insert(0, "run")            # `labrun PROTOCOL.yaml` is `labrun run PROTOCOL.yaml`
    try:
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
    except Exception as exc:  # a usage error from the argument parser (typer's vendored click)
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
            typer.echo(f"labrun: error: {exc.format_message()} (see labrun --help)", err=True)
            return 2
        raise
    return 0


def run() -> None:
    sys.exit(main())


if __name__ == "__main__":
    run()
