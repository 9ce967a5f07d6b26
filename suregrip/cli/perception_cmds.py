"""`labrun detect`, `render` and `map`: perception on frames, clouds and maps."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import typer

from suregrip.cli.app import app
from suregrip.cli.writing import writing
from suregrip.errors import InputError
from suregrip.output_paths import image_file, output_file, output_folder

#: a cloud whose RANSAC plane holds fewer of its points than this is said to be perhaps no wall (the real
#: ClimbLab boards: 50-55 %; a cube of random points: 1 %)
CLOUD_MIN_WALL_SHARE = 0.2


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
    from suregrip.devices.depth_files import made_by_simulator
    from suregrip.gripper.metrics import ThresholdError, Thresholds
    from suregrip.perception.params import WALLS, DetectParams
    from suregrip.protocol.loading import load_gripper

    if overlay is not None:
        image_file(overlay, "--overlay")
    if debug_dir is not None:
        output_folder(debug_dir, "--debug-dir")
    if wall not in WALLS:
        raise InputError(f"--wall {wall!r}: choose one of {', '.join(WALLS)}")
    if not (math.isfinite(margin_mm) and margin_mm >= 0):
        raise InputError(f"--margin-mm {margin_mm:g}: give a margin of 0 mm or more (0 = paper eq. 5; default 4)")
    model = load_gripper(gripper)
    params = DetectParams(wall=wall, margin_mm=margin_mm)  # type: ignore[arg-type]
    try:
        thresholds = Thresholds(theta_min_deg, gr_min, fu_min)
        thresholds.check_for(model)
    except ThresholdError as exc:
        flag = {"theta_s_min_deg": "--theta-min-deg", "GR_min": "--gr-min", "f_u_min": "--fu-min"}[exc.field]
        raise InputError(f"{flag} {exc.value}: {exc.rule}") from None
    det, terrain = _detect_input(path, model, params, thresholds, intrinsics, depth_units, frame, pose)
    if overlay is not None or debug_dir is not None:
        from suregrip.report.overlay import overlay_bgr, write_png, write_stages

        if overlay is not None:
            with writing(overlay, "the overlay", "--overlay"):
                write_png(overlay, overlay_bgr(det))
        if debug_dir is not None:
            with writing(debug_dir, "the stage images", "--debug-dir"):
                write_stages(det, debug_dir)
    result = det.to_json(model)
    if terrain is not None and "wall_map" not in result:
        # a map file: detection ran on its cells (its virtual camera only reads them), contracts §4.2
        result["wall_map"] = terrain.grid_json()
    result["simulated"] = made_by_simulator(path)
    near = _slopes_to_two_decimals(det, result, theta_min_deg)
    if table:
        from suregrip.report.console import print_detection

        print_detection(result, path, thresholds, map_file=terrain is not None)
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
    """labrun detect's input, read and detected: a point cloud, else a depth frame, recording or map; and the
    wall map a map file held (None for any other input)."""
    from suregrip.devices.cloud_files import CLOUD_SUFFIXES, load_cloud_mm
    from suregrip.devices.depth_files import DEPTH_SUFFIXES, load_depth, load_pose_file, parse_intrinsics_flag
    from suregrip.gripper.evaluate import detect as run_detect
    from suregrip.gripper.evaluate import detect_cloud
    from suregrip.perception.depth_frame import NO_DEPTH

    if path.suffix.lower() in CLOUD_SUFFIXES:
        given = [name for name, value in (("--intrinsics", intrinsics), ("--depth-units", depth_units),
                                          ("--frame", frame)) if value is not None]
        if given:
            raise InputError(f"{path}: is a point cloud; {', '.join(given)} do not apply to it (give --pose for "
                             "its wall, or none for a RANSAC plane)")
        if params.wall == "pose" and pose is None:
            raise InputError(f"{path}: --wall pose needs the cloud-to-world pose (--pose POSE.json); without one "
                             "the cloud's wall is a RANSAC plane (--wall auto)")
        cloud_pose = load_pose_file(pose) if pose is not None else None
        points = load_cloud_mm(path)
        try:
            det = detect_cloud(points, model, params, thresholds, cloud_pose)
        except InputError as exc:    # the pipeline's words are a frame's: say which cloud, in a cloud's terms
            msg = str(exc).removeprefix("point cloud: ")
            if "degenerate" in msg:
                msg = "its points lie on a line (or one point): there is no wall plane to fit; give a cloud of a wall"
            raise InputError(f"{path}: {msg}") from None
        if det.wall.fitted and det.wall.inlier_share < CLOUD_MIN_WALL_SHARE:
            typer.echo(f"labrun: warning: {path}: only {det.wall.inlier_share:.0%} of the points lie on the "
                       "fitted wall plane: this cloud may not be a wall, and its handholds may be noise "
                       "(give --pose for its wall)", err=True)
        return det, None
    if path.suffix.lower() not in DEPTH_SUFFIXES and path.exists() and not path.is_dir():
        raise InputError(f"{path}: unknown input type {path.suffix!r}; labrun detect reads depth images (.npy, "
                         f"16-bit .png), recordings (.bag, .db3) and point clouds (.pcd, .ply)")
    flags = parse_intrinsics_flag(intrinsics) if intrinsics is not None else None
    image = load_depth(path, flags, depth_units, frame, pose)
    try:
        det = run_detect(image.depth, image.intr, model, params, thresholds, image.pose)
    except InputError as exc:
        if str(exc) == NO_DEPTH:   # say which file, and what it holds
            raise InputError(f"{path}: no pixel has a depth (every one is 0 or NaN); give a frame the camera "
                             "measured") from None
        raise
    return det, image.terrain


@app.command()
def render(
    scene: Annotated[str, typer.Argument(help="Built-in scene: cone50, cone60, cone70, fig7, climblab-boulder, "
                                              "climblab-testfield.")],
    out: Annotated[Path, typer.Argument(help="Output depth image (.npy or .png); a sidecar OUT.json is written.")],
    distance_mm: Annotated[float, typer.Option(help="Camera distance from the wall, mm.")] = 450.0,
    seed: Annotated[int, typer.Option(help="Seed of the sensor noise.")] = 0,
    clean: Annotated[bool, typer.Option("--clean", help="No sensor noise or holes (still 1 mm quantised).")] = False,
    tilt_deg: Annotated[float, typer.Option(help="Tilt the camera this far off the wall's normal (below the "
                                                 "target, looking up the wall), as a hand-eye camera.")] = 0.0,
    yaw_deg: Annotated[float, typer.Option(help="... and turn it this far to the side.")] = 0.0,
) -> None:
    """Render a simulated D435i depth frame of a built-in scene, with ground truth and the camera pose beside it."""
    from suregrip.devices.depth_files import save_depth
    from suregrip.sim.noise import D435iNoise
    from suregrip.sim.scenes import BUILTIN, oblique_view

    if scene not in BUILTIN:
        raise InputError(f"scene {scene!r} is not built in; choose one of {', '.join(BUILTIN)}")
    if not 150 <= distance_mm <= 5000:
        raise InputError(f"--distance-mm {distance_mm}: give a camera distance between 150 and 5000 mm")
    for flag, value in (("--tilt-deg", tilt_deg), ("--yaw-deg", yaw_deg)):
        if not -75 <= value <= 75:
            raise InputError(f"{flag} {value}: give an angle between -75 and 75 degrees")
    if seed < 0:
        raise InputError(f"--seed {seed}: give a whole number 0 or more (the sensor noise's seed)")
    output_file(out, "OUT", (".npy", ".png"), kind="depth image")
    rendered = BUILTIN[scene](distance_mm)
    if tilt_deg or yaw_deg:
        rendered = oblique_view(rendered, tilt_deg, yaw_deg)
    noise = None if clean else D435iNoise()
    depth = rendered.frame(noise, seed)
    if not (depth > 0).any():     # nothing to detect on: say why rather than write an empty frame
        why = (f"the camera is nearer than a D435i measures ({noise.min_z_mm:g} mm): give --distance-mm "
               f"{noise.min_z_mm:g} or more, or --clean" if noise is not None and distance_mm < noise.min_z_mm
               else "the camera sees no surface of the scene: give a smaller --tilt-deg / --yaw-deg or another "
                    "--distance-mm" if noise is None
               else f"with the D435i's errors no pixel keeps a depth (it measures {noise.min_z_mm:g} mm to "
                    f"{noise.max_z_mm / 1000:g} m and loses surfaces seen edge-on): give a smaller --tilt-deg / "
                    "--yaw-deg, another --distance-mm, or --clean")
        raise InputError(f"{scene}: no pixel of the rendered frame has a depth; {why}")
    truth = dict(rendered.truth, seed=seed, noise=not clean, simulated=True)
    with writing(out, "the depth image", "OUT"):
        save_depth(out, depth, rendered.intr, rendered.pose, {"simulated": True, "truth": truth})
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
    from suregrip.devices.depth_files import check_faces_wall, made_by_simulator, sidecar_path
    from suregrip.devices.terrain_files import load_views, map_frames, save_map
    from suregrip.perception.terrain_map import fuse_views

    if not (cell_mm > 0 and cell_mm <= 50):
        raise InputError(f"--cell-mm {cell_mm}: give a cell size between 0 and 50 mm")
    output_file(out, "--out", (".npy",), kind="terrain map")
    bounds_mm = None
    if bounds is not None:
        try:
            bounds_mm = tuple(float(v) for v in bounds.split(","))
        except ValueError:
            bounds_mm = ()
        if len(bounds_mm) != 4 or not (bounds_mm[0] < bounds_mm[1] and bounds_mm[2] < bounds_mm[3]):
            raise InputError(f"--bounds {bounds!r}: give x_min,x_max,y_min,y_max in mm with min < max")
    import numpy as np

    views = load_views(frames, poses)
    for name, view in zip(map_frames(frames, poses), views, strict=True):
        check_faces_wall(view.pose, f"{poses}: the pose of {name}" if poses is not None else sidecar_path(name))
        if not np.any(np.nan_to_num(view.depth) > 0):
            raise InputError(f"{name}: no pixel has a depth (every one is 0 or NaN); leave this frame out of "
                             "the map or give one the camera measured")
    tmap = fuse_views(views, cell_mm, bounds_mm)
    s = tmap.summary()
    if bounds_mm is not None and s["cells_seen"] == 0:
        raise InputError(f"--bounds {bounds!r}: no frame sees the wall inside these bounds (world mm, "
                         "x_min,x_max,y_min,y_max); widen them or leave --bounds out")
    if len(views) > 1 and s["cells_multi_view"] == 0:
        raise InputError(f"the {len(views)} frames do not overlap: no map cell is seen by two of them; check the "
                         "poses (camera-to-world, mm) and the frames")
    simulated = any(made_by_simulator(f) for f in map_frames(frames, poses))
    with writing(out, "the terrain map", "--out"):
        save_map(out, tmap, {"simulated": True} if simulated else None)
    made = "SIMULATED frames: " if simulated else ""
    typer.echo(f"{made}{out}: {s['cols']}x{s['rows']} cells of {s['cell_mm']:g} mm from {len(views)} frames; "
               f"{s['cells_seen']} cells seen ({s['cells_multi_view']} by 2+ views), views per seen cell mean "
               f"{s['views_mean']:g} max {s['views_max']}; {s['cells_filled']} gap-filled, {s['cells_unseen']} unseen")
