"""One depth frame to evaluated handholds: perception, then the gripper fit and metrics on each."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from suregrip.geometry import CameraPose, Intrinsics, project
from suregrip.gripper.fit import FingerFit, fit_fingers_arrays, split_fits
from suregrip.gripper.metrics import GraspMetrics, Thresholds, grasp_metrics_stacked
from suregrip.gripper.model import GripperModel
from suregrip.perception.board_plane import tilted_board_pose
from suregrip.perception.cloud_map import CloudWall, cloud_wall, cloud_wall_map
from suregrip.perception.depth_frame import check_depth_range, depth_to_mm
from suregrip.perception.handholds import FrameGeometry, analyse_frame, uses_wall_map
from suregrip.perception.params import DetectParams
from suregrip.perception.sections import SectionProfiles, SectionSpec, split_profiles, stacked_window_profiles
from suregrip.perception.terrain_map import (
    DepthView,
    TerrainMap,
    proud_bounds_mm,
    samples_map,
    view_cell_mm,
    view_samples,
)


@dataclass
class Handhold:
    id: int
    centroid_px: np.ndarray
    centroid_camera_mm: np.ndarray
    centroid_world_mm: np.ndarray | None
    centroid_wall_mm: np.ndarray     # (a right, b up, h of the top) in the frame's wall axes (with wall='local',
                                     # h is the local wall there plus fit.top_relief_mm above it)
    area_px: int
    fit: FingerFit
    metrics: GraspMetrics
    profiles: SectionProfiles
    contour_px: np.ndarray           # in the image detection ran on (the frame, or the wall map's cells)
    contacts_camera_mm: np.ndarray | None = None   # (F, 3) each finger's contact, in centroid_camera_mm's frame
    image_px: np.ndarray | None = None             # (F + 1, 2) centroid then contacts in contour_px's image (NaN: none)

    def to_json(self, gripper: GripperModel) -> dict:
        def num(x: float, nd: int = 2) -> float | None:
            return None if not np.isfinite(x) else round(float(x), nd)

        fingers = []
        for k in range(gripper.finger_count):
            fingers.append({
                "finger": k + 1,
                "upper": bool(gripper.is_upper[k]),
                "contact": bool(self.fit.contact[k]),
                "u_mm": num(self.fit.u_mm[k]),
                "v_mm": num(self.fit.v_mm[k]),
                "slope_deg": num(self.fit.slope_deg[k], 1),
                "observed": bool(self.fit.observed[k]),
                "qualifies": bool(self.metrics.qualifies[k]),
            })
        world = None if self.centroid_world_mm is None else [num(x, 1) for x in self.centroid_world_mm]
        return {
            "id": self.id,
            "centroid_px": [num(x, 1) for x in self.centroid_px],
            "centroid_camera_mm": [num(x, 1) for x in self.centroid_camera_mm],
            "centroid_world_mm": world,
            "area_px": self.area_px,
            "GR": round(self.metrics.GR, 3),
            "f_u": self.metrics.f_u,
            "suitable": self.metrics.suitable,
            "unobserved_fingers": int((self.fit.contact & ~self.fit.observed).sum()),
            "fingers": fingers,
        }


@dataclass
class Detection:
    wall_depth_mm: float
    handholds: list[Handhold] = field(default_factory=list)
    geometry: FrameGeometry | None = None
    map: TerrainMap | None = None          # the wall map detection ran on, when the input was resampled
    map_pose: CameraPose | None = field(default=None, repr=False)   # its virtual camera (as_depth_frame)

    def to_json(self, gripper: GripperModel) -> dict:
        out = {"wall_depth_mm": round(self.wall_depth_mm, 1),
               "handholds": [h.to_json(gripper) for h in self.handholds]}
        if self.map is not None:
            out["wall_map"] = self.map.grid_json()
        return out


def section_spec(geom: FrameGeometry, gripper: GripperModel, params: DetectParams) -> SectionSpec:
    """Section sizes for this frame: at range the band widens to ~2 px, coverage to 1.5 px and the bins
    to a third of a pixel (finer bins would mostly be gaps between points, bridged; a row's few band
    pixels still fall into bins of their own, which the fit's minimum count of bins relies on)."""
    pixel_mm = geom.wall_depth_mm / geom.intr.fx
    return SectionSpec(
        plane_angles_deg=tuple(float(a) for a in gripper.plane_angles_deg),
        half_length_mm=gripper.reach_mm + params.reach_margin_mm,
        band_mm=max(params.band_mm, 2.2 * pixel_mm),
        bin_mm=max(params.bin_mm, pixel_mm / 3),
        smooth_mm=params.smooth_mm,
        cover_mm=1.5 * pixel_mm,
    )


def detect(depth_raw: np.ndarray, intr: Intrinsics, gripper: GripperModel | None = None,
           params: DetectParams | None = None, thresholds: Thresholds | None = None,
           pose: CameraPose | None = None) -> Detection:
    """The SureGrip pipeline on one frame: handholds, each with contacts, slopes, GR, f_u, verdict.

    All candidates of the frame are sectioned and fitted together (one pass of array work per
    frame, not per hold); each hold's result is what it would get alone.
    """
    gripper = gripper or GripperModel()
    params = params or DetectParams()
    thresholds = thresholds or Thresholds()
    check_depth_range(depth_raw, intr)
    if uses_wall_map(params, pose):
        return detect_posed_frame(DepthView(depth_raw, intr, pose), gripper, params, thresholds)
    geom = analyse_frame(depth_raw, intr, params, gripper.reach_mm, pose)
    if pose is None and params.wall == "auto" and geom.wall == "local":
        # no flat board square to the camera: perhaps a flat board seen obliquely (its own plane)
        board = tilted_board_pose(*depth_to_mm(depth_raw, intr), intr)
        if board is not None:
            out = detect_posed_frame(DepthView(depth_raw, intr, board), gripper, params, thresholds)
            for h in out.handholds:
                h.centroid_world_mm = None       # the board's frame is found, the world's is not known
            return out
    out = Detection(geom.wall_depth_mm, geometry=geom)
    cands = geom.candidates
    if not cands:
        return out
    stacked = stacked_window_profiles(geom.rays, [c.window for c in cands], [c.centroid_ab_mm for c in cands],
                                      section_spec(geom, gripper, params))
    n = len(cands)
    fit_all, top = fit_fingers_arrays(stacked, n, gripper, params.slope_window_mm, params.min_observed_share)
    metrics = grasp_metrics_stacked(fit_all.contact, fit_all.slope_deg, fit_all.observed, n, gripper,
                                    thresholds)
    keep = np.flatnonzero(top >= params.min_height_mm)     # NaN (nothing seen) is dropped too
    if not keep.size:
        return out
    fits = split_fits(fit_all, top, gripper.finger_count)
    profiles = split_profiles(stacked, gripper.n_planes)
    # the top's relief is above the wall behind the hold; its point in the frame's axes adds that wall
    wall_h = np.array([cands[i].wall_h_mm for i in keep])
    top_k = top[keep]
    wall_pts = np.column_stack([np.array([cands[i].centroid_ab_mm for i in keep]), top_k + wall_h])
    cams = geom.frame.to_camera(wall_pts)
    pixels = project(cams, intr)
    worlds = pose.to_world(cams) if pose is not None else None
    # every kept hold's contacts at once, (holds, fingers, 3) in the frame's wall axes: |u| along the
    # finger's direction, O - v above the wall there
    lam = np.deg2rad(gripper.finger_angles_deg)
    n_f = gripper.finger_count
    u = np.abs(fit_all.u_mm.reshape(n, n_f)[keep])
    v = fit_all.v_mm.reshape(n, n_f)[keep]
    contact_wall = np.stack([wall_pts[:, :1] + u * np.cos(lam), wall_pts[:, 1:2] + u * np.sin(lam),
                             top_k[:, None] + gripper.palm_clearance_mm - v + wall_h[:, None]], axis=-1)
    contact_cam = geom.frame.to_camera(contact_wall.reshape(-1, 3)).reshape(len(keep), n_f, 3)
    image_px = np.concatenate([pixels[:, None, :], project(contact_cam, intr)], axis=1)
    for j, i in enumerate(keep.tolist()):
        out.handholds.append(Handhold(
            id=j + 1, centroid_px=pixels[j], centroid_camera_mm=cams[j],
            centroid_world_mm=None if worlds is None else worlds[j], centroid_wall_mm=wall_pts[j],
            area_px=cands[i].region.area_px, fit=fits[i], metrics=metrics[i], profiles=profiles[i],
            contour_px=cands[i].region.contour, contacts_camera_mm=contact_cam[j], image_px=image_px[j],
        ))
    return out


def detect_on_map(tmap: TerrainMap, gripper: GripperModel | None = None, params: DetectParams | None = None,
                  thresholds: Thresholds | None = None) -> Detection:
    """The pipeline on a wall map (fused views, a posed frame, a heightfield): handholds in world
    coordinates; centroid_px and area_px are map cells (column, row)."""
    depth, intr, vpose = tmap.as_depth_frame()
    out = detect(depth, intr, gripper, map_params(params or DetectParams(), tmap.cell_mm), thresholds, vpose)
    out.map, out.map_pose = tmap, vpose
    return out


def _odd_at_least(value: float, low: int) -> int:
    k = max(int(round(value)), low)
    return k if k % 2 else k + 1


def map_params(params: DetectParams, cell_mm: float) -> DetectParams:
    """The pixel-sized clean-up of DetectParams (median, closing, smallest area), which is tuned for a
    pixel of about 1 mm at the wall, rescaled to map cells coarser than 1.5 mm (a point cloud's);
    finer maps keep it as given."""
    if cell_mm <= 1.5:
        return params
    return replace(params, median_ksize=_odd_at_least(params.median_ksize / cell_mm, 1),
                   close_ksize=_odd_at_least(params.close_ksize / cell_mm, 3),
                   min_area_px=max(int(round(params.min_area_px / cell_mm**2)), 8))


def _on_map(params: DetectParams) -> DetectParams:
    """A frame's or cloud's parameters on its wall map: the map is square to its wall ('pose' and
    'plane' are how the map was made: 'auto' on it), and a hold with a hidden side is centred on
    its seen outline."""
    wall = params.wall if params.wall in ("mode", "local") else "auto"
    centroid = "outline" if params.centroid == "footprint" else params.centroid
    return replace(params, wall=wall, centroid=centroid)


def detect_posed_frame(view: DepthView, gripper: GripperModel, params: DetectParams,
                       thresholds: Thresholds) -> Detection:
    """An oblique frame with its pose: resampled into a wall map first, so sections and slopes are in
    the wall and a hold hidden behind another is a gap, not part of it. Centroids are given back in
    the frame's camera and pixels; a hold whose surround went partly unseen is centred on its seen
    outline (centroid 'outline').

    The fine map covers only what may hold a handhold: a coarse map of every eighth sample (cells of
    local_cell_mm) shows what stands min_height_mm proud of the wall, and the fine one spans that
    grown by what detection looks at around a hold (the gripper's reach and margin, half the local
    wall's window, two coarse cells), with the very cells the whole view's map would have there."""
    samples = view_samples(view)
    coarse = samples_map(samples, params.local_cell_mm, stride=8)
    pad = max(gripper.reach_mm + params.reach_margin_mm, params.local_window_mm / 2) + 2 * params.local_cell_mm
    tmap = samples_map(samples, view_cell_mm(view), proud_bounds_mm(coarse, params.min_height_mm, pad))
    out = detect_on_map(tmap, gripper, _on_map(params), thresholds)
    pose, vpose = view.pose, out.map_pose
    for h in out.handholds:
        h.centroid_camera_mm = pose.to_camera(h.centroid_world_mm)
        h.centroid_px = project(h.centroid_camera_mm, view.intr)
        h.contacts_camera_mm = pose.to_camera(vpose.to_world(h.contacts_camera_mm))
    axis = pose.rotation[:, 2]
    along = -float(axis[2])
    out.wall_depth_mm = float(pose.position_mm[2] / along) if along > 1e-6 else float("nan")
    return out


@dataclass
class CloudDetection(Detection):
    wall: CloudWall | None = None

    def to_json(self, gripper: GripperModel) -> dict:
        out = super().to_json(gripper)
        if self.wall is not None:
            out["wall_fit"] = {"source": "ransac" if self.wall.fitted else "pose",
                               "inlier_share": round(self.wall.inlier_share, 3),
                               "cloud_to_wall": self.wall.cloud_to_wall.to_dict()}
        return out


def detect_cloud(points_mm: np.ndarray, gripper: GripperModel | None = None, params: DetectParams | None = None,
                 thresholds: Thresholds | None = None, pose: CameraPose | None = None) -> CloudDetection:
    """The pipeline on a point cloud: its wall (the pose's, cloud-to-world, else a RANSAC plane), the
    points binned into a wall map, detection on the map. centroid_world_mm is in the wall frame (the
    world's with a pose), centroid_camera_mm in the cloud's frame, centroid_px a map cell."""
    params = params or DetectParams()
    wall = cloud_wall(points_mm, pose)
    tmap = cloud_wall_map(points_mm, wall)
    # a cloud's board is natural terrain for the map's 'auto' (flat but for holds that touch): 'local'
    # splits touching holds where 'mode' would merge them
    on_map = _on_map(replace(params, wall="local") if params.wall == "auto" else params)
    det = detect_on_map(tmap, gripper, on_map, thresholds)
    vpose = det.map_pose
    for h in det.handholds:
        h.centroid_camera_mm = wall.cloud_to_wall.to_camera(h.centroid_world_mm)
        h.contacts_camera_mm = wall.cloud_to_wall.to_camera(vpose.to_world(h.contacts_camera_mm))
    sensor_height = float(wall.cloud_to_wall.to_world(np.zeros(3))[2])
    return CloudDetection(abs(sensor_height), det.handholds, det.geometry, tmap, vpose, wall=wall)
