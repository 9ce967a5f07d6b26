"""Depth image -> handhold candidates: wall, mask, regions, wall-frame points (wall_rays.WallRays),
centroids."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np

from suregrip.errors import InputError
from suregrip.geometry import CameraPose, Intrinsics, deproject
from suregrip.perception.depth_frame import MIN_DEPTH_MM, NO_DEPTH, check_layout, depth_to_mm
from suregrip.perception.local_wall import (
    LocalWall,
    above_wall,
    cell_px_for,
    coarse_mean,
    estimate_local_wall,
    flat_share,
)
from suregrip.perception.localize import (
    circle_centre_ab,
    footprint_centroids_ab,
    mean_centroid_ab,
    region_near,
    region_top,
    seen_outline,
)
from suregrip.perception.mask import Region, clean_binary_mask, clean_regions, find_regions
from suregrip.perception.params import DetectParams
from suregrip.perception.split import hold_markers, regions_from_labels, watershed_labels
from suregrip.perception.wall import WallFrame, WallPlane, fit_wall_plane
from suregrip.perception.wall_rays import Crop, WallRays


@dataclass
class Candidate:
    """A region with its wall-frame centroid and the image window the gripper fit looks at."""

    region: Region
    centroid_ab_mm: np.ndarray
    window: tuple[int, int, int, int]    # x0, y0, x1, y1 (exclusive)
    rays: WallRays = field(repr=False)
    wall_h_mm: float = 0.0     # height of the (local) wall at the centroid in the frame's relief; 0 for 'mode'

    @property
    def surround(self) -> Crop:
        """The window as wall-frame points (computed on demand; the pipeline never needs it)."""
        return self.rays.crop(*self.window)


@dataclass
class FrameGeometry:
    raw: np.ndarray              # the frame as given, in depth units
    intr: Intrinsics
    plane: WallPlane
    frame: WallFrame
    wall_depth_mm: float
    candidates: list[Candidate] = field(default_factory=list)
    rays: WallRays | None = None     # depth hole-filled over the candidates' windows
    wall: str = "mode"               # the wall estimate used ('auto' resolved: 'mode', 'plane' or 'local')
    local_wall: LocalWall | None = field(default=None, repr=False)
    # wall='local': (H, W) float32 measured relief above the local wall, -inf where unmeasured
    above_wall_mm: np.ndarray | None = field(default=None, repr=False)


@lru_cache(maxsize=16)
def _square_axes(up_camera: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wall axes of a camera square to the wall (they depend on the pose only, not the wall depth)."""
    f = WallFrame.from_plane(WallPlane.square(1.0), np.asarray(up_camera))
    for e in (f.e_x, f.e_y, f.e_z):
        e.flags.writeable = False
    return f.e_x, f.e_y, f.e_z


def _mode_hist(raw: np.ndarray, scale: float) -> tuple[float, np.ndarray, int, float]:
    """Wall depth as the mode of raw counts in 1 mm bins: (depth mm, histogram, mode bin, bin width mm)."""
    hist = np.bincount(raw[::2, ::2].ravel(), minlength=2)     # every other pixel is sample enough
    hist[0] = 0
    if not hist.any() and cv2.countNonZero(raw) == 0:   # the sample saw no depth; did the frame?
        raise InputError(NO_DEPTH)
    if scale < 1.0:   # bins of 1 mm whatever the depth unit, centred on whole mm (as the float path rounds)
        per = max(int(round(1.0 / scale)), 1)
        shifted = np.concatenate([np.zeros(per // 2, hist.dtype), hist])
        hist = np.add.reduceat(shifted, np.arange(0, len(shifted), per))
        m = int(np.argmax(hist))
        return m * per * scale, hist, m, per * scale
    m = int(np.argmax(hist))
    return float(m) * scale, hist, m, scale


def _below_mask(raw: np.ndarray, d_w: float, scale: float, margin_mm: float) -> np.ndarray:
    """The 0/255 mask of raw counts margin_mm in front of the wall depth d_w (one cv2.inRange)."""
    limit = (d_w - margin_mm) / scale
    # 0 < raw < limit, as inclusive integer bounds for cv2.inRange
    upper = int(np.ceil(limit)) - 1
    if upper < 1:
        return np.zeros(raw.shape, np.uint8)
    return cv2.inRange(raw, 1, min(upper, 65535))


def _is_flat(hist: np.ndarray, mode_bin: int, bin_mm: float, params: DetectParams) -> bool:
    """wall='auto': whether the frame is a flat board (enough of it within flat_tol_mm of the mode)."""
    tol = int(round(params.flat_tol_mm / max(bin_mm, 1e-9)))
    return flat_share(hist, mode_bin, tol) >= params.flat_share


def _local_mask(relief: np.ndarray | None, valid: np.ndarray, d_w: float, intr: Intrinsics,
                params: DetectParams, z_mm: np.ndarray | None = None) -> tuple[LocalWall, np.ndarray, np.ndarray]:
    """wall='local': the local wall, the relief above it (float32, (H, W), -inf where unmeasured)
    and the 0/255 mask of measured pixels more than margin_mm above it. z_mm: the depth whose
    relief this is (relief = d_w - z_mm, z_mm 0 where unmeasured), when the caller has it; the
    relief image is then not needed (None)."""
    cell = cell_px_for(d_w, intr.fx, params.local_cell_mm)
    coarse = None
    if z_mm is not None:      # relief = d_w - z: its cell means from the depth's, which is 0 where unmeasured
        z_c, seen = coarse_mean(z_mm, valid, cell, zero_where_invalid=True)
        coarse = (np.subtract(np.float32(d_w), z_c, out=z_c), seen)
    lw = estimate_local_wall(relief, valid, cell, params.local_window_mm, cell * d_w / intr.fx, coarse=coarse)
    if z_mm is not None:
        above, mask = above_wall(z_mm, valid, np.float32(d_w), lw.wall_mm, np.float32(params.margin_mm))
        return lw, above, mask
    above = cv2.subtract(relief, lw.wall_mm)
    np.copyto(above, -np.inf, where=~valid)       # unmeasured: below everything, so never in the mask
    mask = cv2.compare(above, float(params.margin_mm), cv2.CMP_GT)
    return lw, above, mask


def _local_regions(mask: np.ndarray, lw: LocalWall, params: DetectParams) -> list[Region]:
    """wall='local': one region per hold, touching holds cut along the valleys between them."""
    if params.split_dynamic_mm <= 0:
        return find_regions(mask, params.min_area_px)
    rel = lw.relief_coarse_mm
    n, markers = hold_markers(rel, lw.seen_coarse, params.split_dynamic_mm, params.split_cap_mm,
                              params.min_height_mm)
    if n == 0:
        return []
    inside = lw.seen_coarse & (rel > params.margin_mm)     # NaN compares False; margin_mm >= 0
    labels = watershed_labels(rel, inside | (markers > 0), markers, n, scale_mm=0.25)
    return regions_from_labels(mask, labels, n, params.min_area_px, lw.cell_px)


def _arc_deg(a_mm: np.ndarray, b_mm: np.ndarray, centre_ab: np.ndarray, sector_deg: float = 10.0) -> float:
    """How much of the circle around centre_ab the points cover: the sectors of sector_deg holding one."""
    ang = np.degrees(np.arctan2(b_mm - centre_ab[1], a_mm - centre_ab[0])) + 180.0
    sectors = np.unique(np.minimum((ang // sector_deg).astype(np.int64), int(360 / sector_deg) - 1))
    return float(sectors.size * sector_deg)


def _outline_centroid(region: Region, rays: WallRays, params: DetectParams, footprint_ab: np.ndarray,
                      pixel_mm2: float) -> np.ndarray | None:
    """centroid='outline': the seen outline's circle centre when much of the region's surround went
    unmeasured (more than outline_unseen_share) and the seen outline spans outline_min_arc_deg of
    that circle and is one (outline_circle_share of it on the circle), else the footprint centroid
    (see localize.seen_outline). None for a region so
    surrounded of less wall than shadowed_min_area_mm2 (pixel_mm2 a pixel's): a piece of a hold cut
    off by a shadow or the view's edge."""
    x, y, w, h = region.box
    height, width = rays.raw.shape
    x0, y0, x1, y1 = max(x - 1, 0), max(y - 1, 0), min(x + w + 1, width), min(y + h + 1, height)
    mask = np.zeros((y1 - y0, x1 - x0), bool)
    mask[y - y0 : y - y0 + h, x - x0 : x - x0 + w] = region.mask
    edge, share = seen_outline(mask, rays.observed[y0:y1, x0:x1])
    if share <= params.outline_unseen_share:
        return footprint_ab
    if region.area_px * pixel_mm2 < params.shadowed_min_area_mm2:
        return None
    rr, cc = np.nonzero(edge)
    a, b = rays.a_mm[y0:y1, x0:x1][rr, cc], rays.b_mm[y0:y1, x0:x1][rr, cc]
    centre = circle_centre_ab(a, b)
    if centre is None or _arc_deg(a, b, centre) < params.outline_min_arc_deg:
        return footprint_ab
    if _circle_share(a, b, centre) < params.outline_circle_share:
        return footprint_ab
    return centre


def _circle_share(a_mm: np.ndarray, b_mm: np.ndarray, centre_ab: np.ndarray, tol_mm: float = 2.0) -> float:
    """The share of the points within tol_mm of the circle about centre_ab through their median radius."""
    r = np.hypot(a_mm - centre_ab[0], b_mm - centre_ab[1])
    return float(np.mean(np.abs(r - np.median(r)) <= tol_mm))


def uses_wall_map(params: DetectParams, pose: CameraPose | None) -> bool:
    """Whether a frame is first resampled into a wall map (wall='pose', or 'auto' with an oblique
    pose): relief above the pose's wall on a regular grid, the unseen cells unobserved."""
    if params.wall == "pose" and pose is None:
        raise InputError("detect: wall 'pose' needs the camera pose (sidecar camera_pose or --pose POSE.json)")
    if params.wall == "pose":
        return True
    if params.wall != "auto" or pose is None:
        return False
    axis_world = pose.rotation[:, 2]          # the optical axis in the world
    off_normal = math.degrees(math.acos(min(1.0, max(-1.0, -float(axis_world[2])))))
    return off_normal > params.oblique_deg


@dataclass
class WallEstimate:
    """Stage 1 of a frame: the wall its relief is measured above, and the 0/255 mask of what stands
    margin_mm proud of it (an image: `mask`)."""

    wall: str                        # 'mode', 'plane' or 'local' ('auto' resolved)
    plane: WallPlane
    frame: WallFrame
    depth_mm: float                  # where the optical axis meets the wall
    mask: np.ndarray                 # (H, W) uint8 0/255
    local: LocalWall | None = None   # wall='local'
    above_mm: np.ndarray | None = None   # wall='local': relief above the local wall, -inf unmeasured
    z_mm: np.ndarray | None = None   # the frame in float32 mm (0 unmeasured), when the estimate made it


def _square_frame(plane: WallPlane, up_camera: np.ndarray) -> WallFrame:
    """The wall frame of a wall square to the camera (its axes depend on the pose only: cached)."""
    return WallFrame(np.array([0.0, 0.0, plane.depth_on_axis_mm]), *_square_axes(tuple(up_camera.tolist())))


def _checked_wall_depth(d_w: float) -> float:
    """The wall's depth on the optical axis, if a camera could have measured it: never a wall at 0 mm (the mode
    of a frame in the wrong units) that would pass as an empty wall."""
    if d_w < MIN_DEPTH_MM:
        raise InputError(f"depth frame: the wall comes out at {d_w:.3g} mm, nearer than a depth camera measures "
                         f"({MIN_DEPTH_MM:g} mm at least); check the frame's depth units (mm, or counts with "
                         "depth_units)")
    return d_w


def _wall_of_counts(raw: np.ndarray, intr: Intrinsics, params: DetectParams, up_camera: np.ndarray) -> WallEstimate:
    """estimate_wall on uint16 counts without a plane: the mode, then one threshold for the mask (or
    the local wall), straight on the counts."""
    scale = intr.depth_scale_mm
    d_w, hist, mode_bin, bin_mm = _mode_hist(raw, scale)
    _checked_wall_depth(d_w)
    wall = params.wall
    if wall == "auto":
        wall = "mode" if _is_flat(hist, mode_bin, bin_mm, params) else "local"
    plane = WallPlane.square(d_w)
    frame = _square_frame(plane, up_camera)
    if wall == "mode":
        return WallEstimate(wall, plane, frame, float(d_w), _below_mask(raw, d_w, scale, params.margin_mm))
    z = raw.astype(np.float32)
    if scale != 1:
        z *= np.float32(scale)
    # square to the camera: relief = d_w - z, which _local_mask works out from z itself
    lw, above, mask = _local_mask(None, raw > 0, d_w, intr, params, z)
    return WallEstimate(wall, plane, frame, float(d_w), mask, lw, above, z)


def estimate_wall(raw: np.ndarray, intr: Intrinsics, params: DetectParams, up_camera: np.ndarray) -> WallEstimate:
    """The wall of a frame: the paper's mode, a RANSAC plane, or the local wall (params.wall)."""
    if params.wall == "pose":
        raise InputError("detect: wall 'pose' is a wall map's; resample the frame first (terrain_map.single_view_map)")
    if params.wall != "plane" and raw.dtype == np.uint16:
        return _wall_of_counts(raw, intr, params, up_camera)
    z, valid = depth_to_mm(raw, intr)
    wall = params.wall
    if wall == "plane":
        vv, uu = np.mgrid[0 : intr.height : 4, 0 : intr.width : 4]
        zs = z[::4, ::4]
        ok = zs > 0
        plane = fit_wall_plane(deproject(uu[ok], vv[ok], zs[ok], intr))
        _checked_wall_depth(plane.depth_on_axis_mm)
        vv, uu = np.mgrid[0 : intr.height, 0 : intr.width]
        relief = np.where(valid, plane.relief_mm(deproject(uu, vv, z, intr)), -np.inf)
        mask = (relief > params.margin_mm).astype(np.uint8) * 255
        return WallEstimate(wall, plane, WallFrame.from_plane(plane, up_camera), plane.depth_on_axis_mm, mask)
    # the mode of the valid depths in 1 mm bins (half up, as _mode_hist), on every other pixel; the
    # unmeasured ones (z = 0) are binned too, into bin 0, and taken off it again
    half = z[::2, ::2]
    n_valid = np.count_nonzero(valid[::2, ::2])
    if n_valid == 0:
        raise InputError(NO_DEPTH)
    hist = np.bincount(np.floor(half + 0.5).astype(np.int64).ravel())
    hist[0] -= half.size - n_valid
    d_w = _checked_wall_depth(float(np.argmax(hist)))
    if wall == "auto":
        wall = "mode" if _is_flat(hist, int(d_w), 1.0, params) else "local"
    plane = WallPlane.square(d_w)
    frame = WallFrame.from_plane(plane, up_camera)
    if wall == "local":
        lw, above, mask = _local_mask(np.float32(d_w) - z, valid, d_w, intr, params)
        return WallEstimate(wall, plane, frame, float(d_w), mask, lw, above)
    mask = cv2.compare(np.subtract(np.float32(d_w), z), float(params.margin_mm), cv2.CMP_GT)
    mask = cv2.bitwise_and(mask, mask, mask=valid.view(np.uint8))      # none where unmeasured
    return WallEstimate(wall, plane, frame, float(d_w), mask, z_mm=z)


def candidate_regions(est: WallEstimate, params: DetectParams) -> list[Region]:
    """Stage 2: the mask cleaned (median, closing) into regions, touching holds split on a local wall."""
    if est.local is None:
        return clean_regions(est.mask, params.median_ksize, params.close_ksize, params.min_area_px)
    return _local_regions(clean_binary_mask(est.mask, params.median_ksize, params.close_ksize), est.local, params)


@dataclass
class _Windows:
    """Stage 3: the regions that stand proud enough, each with its window (the region and the
    gripper's reach around it); every region's mask in one buffer, as the compiled loops read them."""

    kept: list[tuple[Region, tuple[int, int, int, int]]]
    kept_at: list[int]               # index of each kept region among all
    masks: np.ndarray
    boxes: np.ndarray
    starts: np.ndarray


def hold_windows(raw: np.ndarray, intr: Intrinsics, est: WallEstimate, regions: list[Region],
                 params: DetectParams, reach_mm: float) -> _Windows:
    """Drop regions less than min_height_mm proud of the wall (or never measured); a window each."""
    scale, wall, d_w, above = intr.depth_scale_mm, est.wall, est.depth_mm, est.above_mm
    reach = reach_mm + params.reach_margin_mm
    width, height = intr.width, intr.height
    masks = np.concatenate([r.mask.ravel() for r in regions])
    starts = np.zeros(len(regions), np.int64)
    np.cumsum([r.mask.size for r in regions[:-1]], out=starts[1:])
    boxes = np.array([r.box for r in regions], np.int64)
    # closest measured depth (raw counts), and the highest relief above the local wall (-inf where
    # unmeasured: a region the camera never saw is dropped)
    near_raw = region_near(raw, masks, boxes, starts)
    tops = np.full(len(regions), np.inf) if above is None else region_top(above, masks, boxes, starts)
    kept, kept_at = [], []
    for i, (region, near, top) in enumerate(zip(regions, near_raw.tolist(), tops.tolist(), strict=True)):
        x, y, w, h = region.box
        z_near = d_w if math.isnan(near) else near * scale
        if wall == "mode" and d_w - z_near < params.min_height_mm:
            continue
        if above is not None and not top >= params.min_height_mm:
            continue
        rx = max(math.ceil(reach * intr.fx / max(z_near, 1.0) - w / 2) + 2, 2)
        ry = max(math.ceil(reach * intr.fy / max(z_near, 1.0) - h / 2) + 2, 2)
        window = (max(x - rx, 0), max(y - ry, 0), min(x + w + rx, width), min(y + h + ry, height))
        kept.append((region, window))
        kept_at.append(i)
    return _Windows(kept, kept_at, masks, boxes, starts)


def analyse_frame(depth_raw: np.ndarray, intr: Intrinsics, params: DetectParams, reach_mm: float,
                  pose: CameraPose | None = None) -> FrameGeometry:
    """Everything about a frame that does not depend on the gripper's fingers: the wall
    (estimate_wall), the regions (candidate_regions), then per region its window and centroid."""
    raw = check_layout(depth_raw, intr)
    up_camera = np.array([0.0, -1.0, 0.0]) if pose is None else pose.rotation.T @ np.array([0.0, 1.0, 0.0])
    est = estimate_wall(raw, intr, params, up_camera)
    wall, frame, d_w, lw, above = est.wall, est.frame, est.depth_mm, est.local, est.above_mm
    g = FrameGeometry(raw, intr, est.plane, frame, float(d_w), wall=wall, local_wall=lw, above_wall_mm=above)
    regions = candidate_regions(est, params)
    if not regions:
        return g
    win = hold_windows(raw, intr, est, regions, params, reach_mm)
    kept, kept_at, masks, boxes, starts = win.kept, win.kept_at, win.masks, win.boxes, win.starts
    width, height = intr.width, intr.height
    if not kept:
        return g
    wall_h = None if lw is None else lw.wall_mm
    rays = g.rays = WallRays.build(raw, intr, frame, float(d_w), [window for _, window in kept], wall_h, est.z_mm)
    a_all, b_all = rays.a_mm, rays.b_mm
    if params.centroid in ("footprint", "outline"):
        centroids = footprint_centroids_ab(a_all, b_all, masks, boxes[kept_at], starts[kept_at])
    else:
        centroids = np.full((len(kept), 2), np.nan)
    pixel_mm2 = (d_w / intr.fx) * (d_w / intr.fy)      # a pixel's wall area (a map's cell)
    for (region, window), ab in zip(kept, centroids, strict=True):
        if not np.isfinite(ab).all():       # 'mean', or a footprint of no area: the plain mean of the points
            x, y, w, h = region.box
            ab = mean_centroid_ab(a_all[y : y + h, x : x + w], b_all[y : y + h, x : x + w], region.mask)
        if params.centroid == "outline":
            ab = _outline_centroid(region, rays, params, ab, pixel_mm2)
            if ab is None:
                continue          # a piece of a hold, not a hold
        g.candidates.append(Candidate(region, ab, window, rays))
    if lw is not None:
        # the local wall under each centroid: where the centroid's foot on the reference plane is seen
        ab = np.array([c.centroid_ab_mm for c in g.candidates])
        cam = frame.to_camera(np.column_stack([ab, np.zeros(len(ab))]))
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.rint(cam[:, 0] / cam[:, 2] * intr.fx + intr.ppx)
            v = np.rint(cam[:, 1] / cam[:, 2] * intr.fy + intr.ppy)
        u = np.clip(np.nan_to_num(u), 0, width - 1).astype(np.int64)
        v = np.clip(np.nan_to_num(v), 0, height - 1).astype(np.int64)
        for c, h_w in zip(g.candidates, lw.wall_mm[v, u], strict=True):
            c.wall_h_mm = float(h_w)
    return g
