"""What one trial of each procedure kind does with the bench, and the tidy row(s) it yields.

A procedure returns rows (without trial/rep/status, which the run loop adds) and writes its raw
streams into the run folder's samples/ before it returns.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from suregrip.devices.depth_files import save_depth
from suregrip.devices.interfaces import DeviceError, LimbSample
from suregrip.devices.terrain_files import save_map
from suregrip.errors import InputError
from suregrip.geometry import SQUARE_TO_WALL, CameraPose, look_at
from suregrip.gripper.cone import cone_contacts
from suregrip.gripper.evaluate import detect
from suregrip.gripper.model import GripperModel
from suregrip.gripstate.classify import DecisionStream, classify
from suregrip.gripstate.evaluation import GripStateMonitor, evaluate_trial
from suregrip.gripstate.odometry import RGBDOdometry
from suregrip.perception.terrain_map import DepthView, TerrainMap, fuse_views
from suregrip.protocol.fingers import format_fingers, parse_fingers
from suregrip.sim.scene import TruncatedCone


class TrialFailed(Exception):
    """The trial ran but its result cannot be used (e.g. the gripper never held)."""


@dataclass
class Context:
    bench: object
    folder: object
    gripper: GripperModel
    procedure: object
    trial: int
    condition: dict
    live: Callable[[str], None] = lambda text: None
    #: run events for live watchers (suregrip/runner/events.py); never waited on
    observe: Callable[[dict], None] = lambda event: None


def _pull_once(ctx: Context) -> tuple[float, pd.DataFrame]:
    p = ctx.procedure if ctx.procedure.kind == "pull" else ctx.procedure.pull
    b = ctx.bench
    b.servo.open()
    b.servo.close_grip()
    b.gauge.zero()
    t, f = [], []
    peak = 0.0
    detached = False
    try:
        for r in b.gauge.stream(p.timeout_s, p.sample_rate_hz):
            t.append(r.t_s)
            f.append(r.force_N)
            peak = max(peak, r.force_N)
            ctx.observe({"event": "force", "trial": ctx.trial, "t_s": float(r.t_s), "force_N": float(r.force_N)})
            if peak >= p.min_peak_N and r.force_N < p.detach_drop_fraction * peak:
                detached = True
                break
    except DeviceError:
        _release(b)               # the gauge failed mid-pull: still let go of the hold
        raise
    finally:
        # whatever the gauge delivered is kept, also when it failed mid-pull
        stream = pd.DataFrame({"t_s": np.asarray(t, float), "force_N": np.asarray(f, float)})
        ctx.folder.write_samples(ctx.trial, "force", stream)
    b.servo.open()
    if peak < p.min_peak_N:
        raise TrialFailed(f"peak force {peak:.2f} N is below min_peak_N {p.min_peak_N} N: the gripper never held")
    if not detached:
        raise TrialFailed(f"no detachment within timeout_s = {p.timeout_s} s (peak so far {peak:.2f} N)")
    return peak, stream


def _release(bench) -> None:
    try:
        bench.servo.open()
    except DeviceError:
        pass                      # the error being raised already says what went wrong


def run_pull(ctx: Context) -> list[dict]:
    fingers = parse_fingers(ctx.condition.get("fingers", f"1-{ctx.gripper.finger_count}"), ctx.gripper.finger_count)
    if ctx.bench.world is not None:
        ctx.bench.world.condition["_fingers"] = fingers
    peak, _ = _pull_once(ctx)
    upper = set(ctx.gripper.upper_fingers)
    return [{
        "surface": ctx.condition.get("surface"),
        "surface_incline_deg": ctx.condition.get("surface_incline_deg"),
        "pull_angle_deg": ctx.condition.get("pull_angle_deg"),
        "fingers": format_fingers(fingers),
        "n_f": len(fingers),
        "n_u": sum(f in upper for f in fingers),
        "peak_force_N": round(peak, 4),
    }]


MAX_CONTOUR_POINTS = 200          # a stored outline is thinned to this many vertices (enough to draw it)
HANDHOLDS_SUFFIX = ".handholds.json"


def _made_by(camera) -> dict | None:
    """The sidecar's mark on a frame the simulator made (a sim camera, or a playback of its frames), so
    a later playback or `labrun detect` of the file still says simulated."""
    return {"simulated": True} if getattr(camera, "simulated", False) is True else None


def _frames(ctx: Context, n: int):
    """Capture n frames and save each with its sidecar (intrinsics, depth units, pose: docs/contracts.md §4.2)."""
    cam = ctx.bench.camera
    frames = ctx.bench.camera.capture(n)
    for i, fr in enumerate(frames):
        save_depth(ctx.folder.sample_path(ctx.trial, f"depth{i:02d}", ".npy"), fr.depth, cam.intrinsics, cam.pose,
                   _made_by(cam))
    return frames


def _outline(contour_px) -> list[list[float]]:
    c = np.asarray(contour_px, float).reshape(-1, 2)
    step = max(1, int(np.ceil(len(c) / MAX_CONTOUR_POINTS)))
    return [[round(float(u), 1), round(float(v), 1)] for u, v in c[::step]]


def store_handholds(path, det, gripper: GripperModel, table_ids: dict[int, object] | None = None,
                    frame: str | None = None) -> None:
    """What detection found on one frame, beside it: `labrun detect`'s JSON (docs/contracts.md §4.2) plus each hold's
    outline in pixels and, where the procedure matched it to a row of trials.csv, that row's id (`table_id`)."""
    doc = det.to_json(gripper)
    for h, j in zip(det.handholds, doc["handholds"], strict=True):
        j["contour_px"] = _outline(h.contour_px)
        j["table_id"] = None if table_ids is None else table_ids.get(h.id)
    doc["frame"] = frame
    path.write_text(json.dumps(doc, indent=1, default=str))


def _detections(ctx: Context, n: int, store: bool = True):
    cam = ctx.bench.camera
    dets = [detect(fr.depth, cam.intrinsics, ctx.gripper, pose=cam.pose) for fr in _frames(ctx, n)]
    if store:
        for i, det in enumerate(dets):
            _store_frame(ctx, i, det, None)
    return dets


def _store_frame(ctx: Context, i: int, det, table_ids: dict[int, object] | None) -> None:
    frame = ctx.folder.sample_path(ctx.trial, f"depth{i:02d}", ".npy")
    found = frame.with_name(frame.stem + HANDHOLDS_SUFFIX)
    store_handholds(found, det, ctx.gripper, table_ids, frame.name)
    ctx.observe({"event": "frame", "trial": ctx.trial, "depth": str(frame), "handholds": str(found)})


def run_detect(ctx: Context) -> list[dict]:
    p = ctx.procedure
    dets = _detections(ctx, p.frames, store=False)
    if ctx.bench.camera.pose is None:
        raise TrialFailed("the camera has no pose: give camera_pose in the rig file for world coordinates")
    rows = []
    table_ids: list[dict[int, object]] = [{} for _ in dets]
    for truth in p.handholds:
        gt = np.asarray(truth.position_mm)
        seen = []
        for k, det in enumerate(dets):
            if not det.handholds:
                continue
            c = np.array([h.centroid_world_mm for h in det.handholds])
            d = np.linalg.norm(c[:, :2] - gt[:2], axis=1)
            if d.min() <= p.match_within_mm:
                seen.append(c[int(d.argmin())])
                table_ids[k][det.handholds[int(d.argmin())].id] = truth.id
        pos = np.median(seen, axis=0) if seen else np.full(3, np.nan)
        rows.append({"handhold": truth.id, "x_mm": round(pos[0], 2), "y_mm": round(pos[1], 2),
                     "z_mm": round(pos[2], 2), "gt_x_mm": gt[0], "gt_y_mm": gt[1], "gt_z_mm": gt[2]})
    for k, det in enumerate(dets):
        _store_frame(ctx, k, det, table_ids[k])
    if all(np.isnan(r["x_mm"]) for r in rows):
        raise TrialFailed("no handhold found within match_within_mm of any ground-truth position")
    return rows


def run_slope(ctx: Context) -> list[dict]:
    p = ctx.procedure
    dets = _detections(ctx, p.frames)
    g = ctx.gripper
    cone = TruncatedCone(0.0, 0.0, p.cone.base_diameter_mm, p.cone.height_mm, p.cone.incline_deg)
    cad = cone_contacts(cone, g)
    fits = []
    for det in dets:
        if det.handholds:
            fits.append(max(det.handholds, key=lambda h: h.area_px).fit)
    if not fits:
        raise TrialFailed("the cone was not found in any frame")
    u = np.nanmedian([f.u_mm for f in fits], axis=0)
    v = np.nanmedian([f.v_mm for f in fits], axis=0)
    s = np.nanmedian([f.slope_deg for f in fits], axis=0)
    rows = []
    for plane in range(g.n_planes):
        for side, k in (("L", plane + g.n_planes), ("R", plane)):
            c = cad[k]
            rows.append({"plane": plane + 1, "side": side, "u_mm": round(float(u[k]), 2), "v_mm": round(float(v[k]), 2),
                         "slope_deg": round(float(s[k]), 2),
                         "cad_u_mm": None if c is None else round(c.u_mm, 2),
                         "cad_v_mm": None if c is None else round(c.v_mm, 2),
                         "true_slope_deg": p.cone.incline_deg})
    return rows


def run_evaluate(ctx: Context) -> list[dict]:
    p = ctx.procedure
    dets = _detections(ctx, p.frames)
    best = []
    for det in dets:
        if det.handholds:
            best.append(max(det.handholds, key=lambda h: h.area_px))
    if not best:
        raise TrialFailed(f"sample {ctx.condition.get('sample')!r} was not found in any frame")
    gr = float(np.median([h.metrics.GR for h in best]))
    f_u = int(np.median([h.metrics.f_u for h in best]))
    suitable = int(sum(h.metrics.suitable for h in best)) * 2 > len(best)
    ctx.live(f"GR {gr:.1f}, f_u {f_u}, {'suitable' if suitable else 'unsuitable'}; pulling at 0°")
    peak, _ = _pull_once(ctx)
    return [{"sample": ctx.condition.get("sample"), "GR": gr, "f_u": f_u, "suitable": suitable,
             "peak_force_N": round(peak, 4)}]


SPARK = "▁▂▃▄▅▆▇█"


def _sparkline(values: list[float], width: int = 40) -> str:
    finite = [v for v in values if v == v]
    step = max(1, len(finite) // width)
    return "".join(SPARK[min(max(int(v * 8), 0), 7)] for v in finite[::step])


def _camera_odometry(ctx: Context) -> Callable[[LimbSample], LimbSample]:
    """Replace each limb sample's odometry by visual odometry on a hand-eye frame taken at that moment."""
    cam = ctx.bench.camera
    rotation = cam.pose.rotation if cam.pose is not None else SQUARE_TO_WALL
    vo = RGBDOdometry(cam.intrinsics, initial_pose=CameraPose(rotation, np.zeros(3)))
    lost = 0

    def seen(sample: LimbSample) -> LimbSample:
        nonlocal lost
        frame = cam.capture(1)[0]
        colour = getattr(cam, "last_color", None)
        if colour is None:
            raise DeviceError("camera", None, "gives no colour frames, which visual odometry needs: set color: true "
                              "(realsense) or hand_eye: true (sim) in the rig file")
        result = vo.track(colour, frame.depth)
        lost = 0 if result.ok else lost + 1
        if lost > 10:
            raise DeviceError("camera", None, f"visual odometry lost track for {lost} frames in a row "
                              f"({result.n_inliers} inliers): is the camera looking at the wall?")
        # the first frame is the reference (variance 0): floor it at (0.01 mm)^2
        return LimbSample(sample.t_s, sample.commanded_mm, np.asarray(result.position_mm, float),
                          max(float(result.var_mm2), 1e-4))

    return seen


#: a limb this close to where its trial started is back (well inside a Dynamixel leg's 1-pulse steps at reach)
BACK_TOLERANCE_MM = 0.05


def _back_to_start(ctx: Context, start_mm: np.ndarray, quiet: bool = False) -> None:
    """Move the limb back in a straight line to where the trial started, at the trial's own speed.

    A trial of the paper (001, Sec. 4.3) is one 5 s line from the case's set-up; the next trial starts from
    the same pose, so twenty trials do not walk the leg off its reach. `quiet`: the trial already failed,
    and a return that fails too is only noted (the trial's own error is the one to report).
    """
    p = ctx.procedure
    limb = ctx.bench.limb
    try:
        back = start_mm - np.asarray(limb.pose_mm(), float)
        distance = float(np.linalg.norm(back))
        if distance <= BACK_TOLERANCE_MM:
            return
        speed = float(np.linalg.norm(p.move_mm)) / p.duration_s
        duration = max(distance / speed if speed > 0 else p.duration_s, 2.0 / p.rate_hz)
        ctx.live(f"back to the trial's start: {distance:.1f} mm")
        for _ in limb.move_straight(back, duration, p.rate_hz):
            pass
    except (DeviceError, InputError) as exc:
        if not quiet:
            device, port, cause = ((exc.device, exc.port, exc.cause) if isinstance(exc, DeviceError)
                                   else ("limb", None, str(exc)))
            raise DeviceError(device, port, f"the trial's line is done but the move back to its start failed: "
                                            f"{cause}") from None
        ctx.bench.operator.note(f"trial {ctx.trial}: the limb could not move back to the trial's start: {exc}")


def run_grip_state(ctx: Context) -> list[dict]:
    p = ctx.procedure
    case = str(ctx.condition["case"])
    closed = case.startswith("grasp")
    gripper = "closed" if closed else "open"
    if closed:
        ctx.bench.servo.close_grip()
    else:
        ctx.bench.servo.open()
    monitor = GripStateMonitor(p.baseline_s, p.window)
    decider = DecisionStream(gripper, p.W_th_grasp, p.W_th_release, settle=p.window)
    seen = _camera_odometry(ctx) if p.odometry == "camera" else None
    t, cmd, vo, var, live_w = [], [], [], [], []
    decision = None
    limb = ctx.bench.limb
    start_mm = np.asarray(limb.pose_mm(), float)
    try:
        for s in limb.move_straight(np.asarray(p.move_mm), p.duration_s, p.rate_hz):
            if seen is not None:
                s = seen(s)
            t.append(s.t_s)
            cmd.append(s.commanded_mm)
            vo.append(s.odometry_mm)
            var.append(s.odometry_var_mm2)
            sample = monitor.update(s.t_s, s.commanded_mm, s.odometry_mm, s.odometry_var_mm2)
            live_w.append(sample.W)
            decision = decider.update(s.t_s, sample.W) or decision
            ctx.observe({"event": "w", "trial": ctx.trial, "t_s": float(s.t_s), "W": float(sample.W),
                         "decision": None if decision is None else decision.outcome})
            if len(t) % 5 == 0:
                said = f" → {decision.outcome}" if decision is not None else ""
                ctx.live(f"W {sample.W:.2f} {_sparkline(live_w)}{said}")
        series = evaluate_trial(np.asarray(t), np.asarray(cmd), np.asarray(vo), np.asarray(var), p.baseline_s,
                                p.window)
    except InputError as exc:
        _back_to_start(ctx, start_mm, quiet=True)
        raise DeviceError("limb", None, f"odometry: {exc}") from None
    except Exception:                       # not on Ctrl-C: an interrupted limb stays where it stopped
        _back_to_start(ctx, start_mm, quiet=True)     # so that a retry starts where the trial did
        raise
    ctx.folder.write_samples(ctx.trial, "gripstate", pd.DataFrame(series.frame()))
    _back_to_start(ctx, start_mm)
    final = classify(series.t_s, series.W, gripper, p.W_th_grasp, p.W_th_release, settle=p.window)
    return [{"case": case, "gripper": gripper,
             "W_min": round(series.W_min, 4), "W_max": round(series.W_max, 4),
             "decision": final.outcome, "decided_at_s": round(final.decision_time_s, 3),
             "margin": round(final.margin, 4)}]


def _place_camera(ctx: Context, i: int, view) -> CameraPose:
    """Put the camera at one view: the rig moves it (a simulated camera's move_to), else the operator does."""
    p = ctx.procedure
    cam = ctx.bench.camera
    pose = look_at(view.eye_mm, view.target_mm)
    if hasattr(cam, "move_to"):
        cam.move_to(pose)
        return pose
    if ctx.bench.operator.assume_yes and len(p.views) > 1:
        raise TrialFailed(f"the camera ({cam.identify()}) cannot be moved by the rig and --yes skips the operator "
                          f"who would place it at each of the {len(p.views)} views: run without --yes")
    eye = ", ".join(f"{v:g}" for v in view.eye_mm)
    target = ", ".join(f"{v:g}" for v in view.target_mm)
    if not ctx.bench.operator.confirm(f"view {i + 1}/{len(p.views)}: place the camera at [{eye}] mm looking at "
                                      f"[{target}] mm (world frame), then press Enter"):
        raise TrialFailed(f"view {i + 1} skipped by the operator")
    return pose


def _footprint_views(tmap: TerrainMap, contour_px: np.ndarray) -> tuple[int, int]:
    """Fewest and most frames that saw a measured cell inside a handhold's contour (virtual-camera px = cells)."""
    import cv2

    mask = np.zeros(tmap.shape, np.uint8)
    cv2.fillPoly(mask, [np.rint(np.asarray(contour_px)).astype(np.int32).reshape(-1, 1, 2)], 1)
    v = tmap.views[(mask > 0) & (tmap.views > 0)]
    return (int(v.min()), int(v.max())) if v.size else (0, 0)


def run_map(ctx: Context) -> list[dict]:
    p = ctx.procedure
    cam = ctx.bench.camera
    views, poses_file = [], []
    for i, view in enumerate(p.views):
        pose = _place_camera(ctx, i, view)
        frame = cam.capture(1)[0]
        path = save_depth(ctx.folder.sample_path(ctx.trial, f"view{i:02d}", ".npy"), frame.depth, cam.intrinsics,
                          pose, _made_by(cam))
        poses_file.append({"file": path.name, **pose.to_dict()})
        views.append(DepthView(frame.depth, cam.intrinsics, pose))
        ctx.live(f"view {i + 1}/{len(p.views)} captured")
    poses_path = ctx.folder.sample_path(ctx.trial, "poses", ".json")
    poses_path.write_text(json.dumps(poses_file, indent=1))
    try:
        tmap = fuse_views(views, p.cell_mm, p.bounds_mm)
    except InputError as exc:
        raise TrialFailed(f"no map: {exc}") from None
    map_path = save_map(ctx.folder.sample_path(ctx.trial, "map", ".npy"), tmap,
                        {"poses": poses_path.name, **(_made_by(cam) or {})})
    try:
        depth, intr, vpose = tmap.as_depth_frame()
    except InputError as exc:
        raise TrialFailed(f"{exc} (do the views look at the wall, and do bounds_mm cover what they see?)") from None
    det = detect(depth, intr, ctx.gripper, pose=vpose)
    found = ctx.folder.sample_path(ctx.trial, "map", HANDHOLDS_SUFFIX)
    store_handholds(found, det, ctx.gripper, {h.id: h.id for h in det.handholds}, map_path.name)
    ctx.observe({"event": "frame", "trial": ctx.trial, "depth": str(map_path), "handholds": str(found),
                 "relief": True})             # the map's pixel (u, v) is its cell [v, u]: the outlines fit it
    if not det.handholds:
        s = tmap.summary()
        raise TrialFailed(f"no handhold found on the map ({s['cells_seen']} cells seen, {s['cells_unseen']} unseen)")
    rows = []
    for h in det.handholds:
        c = h.centroid_world_mm
        lo, hi = _footprint_views(tmap, h.contour_px)
        rows.append({"handhold": h.id, "x_mm": round(float(c[0]), 2), "y_mm": round(float(c[1]), 2),
                     "z_mm": round(float(c[2]), 2), "GR": round(float(h.metrics.GR), 3), "f_u": int(h.metrics.f_u),
                     "suitable": bool(h.metrics.suitable),
                     "n_unobserved": int((h.fit.contact & ~h.fit.observed).sum()),
                     "views_min": lo, "views_max": hi})
    n_ok = sum(r["n_unobserved"] == 0 for r in rows)
    ctx.live(f"{len(rows)} handhold(s), {n_ok} with every contact observed")
    return rows


PROCEDURES = {"pull": run_pull, "detect": run_detect, "slope": run_slope, "evaluate": run_evaluate,
              "grip_state": run_grip_state, "map": run_map}
