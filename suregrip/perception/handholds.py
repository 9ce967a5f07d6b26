"""Depth image -> handhold candidates: wall, mask, regions, filled depth, wall-frame points, centroids."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from suregrip.errors import InputError
from suregrip.geometry import CameraPose, Intrinsics, deproject
from suregrip.perception.fill import fill_holes
from suregrip.perception.localize import footprint_centroid, mean_centroid
from suregrip.perception.mask import Region, clean_mask, find_regions
from suregrip.perception.wall import WallFrame, WallPlane, fit_wall_plane, wall_depth_mode_mm


@dataclass(frozen=True)
class DetectParams:
    """Every size in the pipeline; the defaults are the paper's where it gives one."""

    wall: Literal["mode", "plane"] = "mode"
    margin_mm: float = 4.0             # 0 reproduces eq. (5)
    median_ksize: int = 5
    close_ksize: int = 9
    min_area_px: int = 200
    min_height_mm: float = 8.0         # a candidate must stand this proud of the wall to be hooked at all
    centroid: Literal["footprint", "mean"] = "footprint"
    band_mm: float = 4.0               # points within band_mm/2 of a section line; widened to ~2 px at range
    bin_mm: float = 0.5
    smooth_mm: float = 3.0
    slope_window_mm: float = 12.0
    min_observed_share: float = 0.5
    reach_margin_mm: float = 6.0

    def __post_init__(self) -> None:
        for name in ("median_ksize", "close_ksize"):
            k = getattr(self, name)
            if k < 1 or (name == "median_ksize" and k > 1 and k % 2 == 0):
                raise InputError(f"detect parameters: {name} = {k} must be a positive odd size")
        if self.margin_mm < 0:
            raise InputError(f"detect parameters: margin_mm = {self.margin_mm} must be >= 0")
        if self.wall not in ("mode", "plane"):
            raise InputError(f"detect parameters: wall must be 'mode' or 'plane', not {self.wall!r}")
        if self.centroid not in ("footprint", "mean"):
            raise InputError(f"detect parameters: centroid must be 'footprint' or 'mean', not {self.centroid!r}")


@dataclass
class Crop:
    """Wall-frame points of an image window, with which of them the camera really measured."""

    x0: int
    y0: int
    points_wall_mm: np.ndarray   # (h, w, 3)
    observed: np.ndarray         # (h, w) bool


@dataclass
class Candidate:
    region: Region
    centroid_ab_mm: np.ndarray
    surround: Crop               # the window the gripper fit looks at


@dataclass
class FrameGeometry:
    raw: np.ndarray              # the frame as given, in depth units
    intr: Intrinsics
    plane: WallPlane
    frame: WallFrame
    wall_depth_mm: float
    candidates: list[Candidate] = field(default_factory=list)


def depth_to_mm(depth_raw: np.ndarray, intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Raw z16 (or float depth units) to float32 mm with the valid-pixel mask; rejects non-depth."""
    d = check_depth_frame(depth_raw, intr)
    z = d.astype(np.float32) * np.float32(intr.depth_scale_mm)
    valid = np.isfinite(z) & (z > 0)
    return np.where(valid, z, 0).astype(np.float32), valid


def check_depth_frame(depth_raw: np.ndarray, intr: Intrinsics) -> np.ndarray:
    d = np.asarray(depth_raw)
    if d.ndim != 2:
        raise InputError(f"depth frame must be a 2-D image, got shape {d.shape}")
    if d.shape != (intr.height, intr.width):
        raise InputError(
            f"depth frame is {d.shape[1]}x{d.shape[0]} but the intrinsics say {intr.width}x{intr.height}"
        )
    if not (np.issubdtype(d.dtype, np.integer) or np.issubdtype(d.dtype, np.floating)) or d.dtype == np.bool_:
        raise InputError(f"depth frame has dtype {d.dtype}; expected uint16 depth units")
    if np.issubdtype(d.dtype, np.floating):
        ok = np.isfinite(d) & (d > 0)
    else:
        ok = d > 0
    if not ok.any():
        raise InputError("depth frame has no valid pixels (all zero or NaN)")
    return d


def _window(g: FrameGeometry, x0: int, y0: int, x1: int, y1: int) -> Crop:
    """Hole-filled, deprojected wall-frame points of one image window."""
    raw = g.raw[y0:y1, x0:x1]
    z = raw.astype(np.float32) * np.float32(g.intr.depth_scale_mm)
    valid = np.isfinite(z) & (z > 0)
    if not valid.all():
        z = fill_holes(z, valid)
        z = np.where(np.isfinite(z), z, np.float32(g.wall_depth_mm))
    v = np.arange(y0, y1, dtype=np.float32)[:, None]
    u = np.arange(x0, x1, dtype=np.float32)[None, :]
    intr = g.intr
    x = (u - np.float32(intr.ppx)) * (z / np.float32(intr.fx))
    y = (v - np.float32(intr.ppy)) * (z / np.float32(intr.fy))
    m = g.frame.matrix.astype(np.float32)
    o = g.frame.origin.astype(np.float32)
    xo, yo, zo = x - o[0], y - o[1], z - o[2]
    pts = np.stack([m[i, 0] * xo + m[i, 1] * yo + m[i, 2] * zo for i in range(3)], axis=-1)
    return Crop(x0, y0, pts, valid)


def analyse_frame(depth_raw: np.ndarray, intr: Intrinsics, params: DetectParams, reach_mm: float,
                  pose: CameraPose | None = None) -> FrameGeometry:
    """Everything about a frame that does not depend on the gripper's fingers."""
    raw = check_depth_frame(depth_raw, intr)
    scale = intr.depth_scale_mm
    up_camera = pose.rotation.T @ np.array([0.0, 1.0, 0.0]) if pose is not None else np.array([0.0, -1.0, 0.0])
    if params.wall == "mode" and raw.dtype == np.uint16:
        # fast path on raw counts: mode, then one threshold for the mask
        sample = raw[::2, ::2]
        hist = np.bincount(sample.ravel(), minlength=2)
        hist[0] = 0
        if scale < 1.0:   # bins of 1 mm whatever the depth unit
            per = max(int(round(1.0 / scale)), 1)
            hist = np.add.reduceat(hist, np.arange(0, len(hist), per))
            d_w = (float(np.argmax(hist)) + 0.5) * per * scale
        else:
            d_w = float(np.argmax(hist)) * scale
        plane = WallPlane.square(d_w)
        limit = (d_w - params.margin_mm) / scale
        raw_mask = ((raw > 0) & (raw < limit)).astype(np.uint8) * 255
    else:
        z, valid = depth_to_mm(raw, intr)
        if params.wall == "mode":
            d_w = wall_depth_mode_mm(z)
            plane = WallPlane.square(d_w)
            relief = np.where(valid, d_w - z, -np.inf)
        else:
            vv, uu = np.mgrid[0 : intr.height : 4, 0 : intr.width : 4]
            zs = z[::4, ::4]
            ok = zs > 0
            plane = fit_wall_plane(deproject(uu[ok], vv[ok], zs[ok], intr))
            vv, uu = np.mgrid[0 : intr.height, 0 : intr.width]
            relief = np.where(valid, plane.relief_mm(deproject(uu, vv, z, intr)), -np.inf)
            d_w = plane.depth_on_axis_mm
        raw_mask = (relief > params.margin_mm).astype(np.uint8) * 255
    frame = WallFrame.from_plane(plane, up_camera)
    g = FrameGeometry(raw, intr, plane, frame, float(d_w))
    mask = clean_mask(raw_mask, params.median_ksize, params.close_ksize)
    reach = reach_mm + params.reach_margin_mm
    for region in find_regions(mask, params.min_area_px):
        x, y, w, h = region.box
        sub = raw[y : y + h, x : x + w][region.mask]
        sub = sub[sub > 0]
        z_near = float(sub.min()) * scale if sub.size else d_w
        if params.wall == "mode" and d_w - z_near < params.min_height_mm:
            continue
        # one window per hold: the region and the gripper's reach around it
        rx = int(np.ceil(reach * intr.fx / max(z_near, 1.0) - w / 2)) + 2
        ry = int(np.ceil(reach * intr.fy / max(z_near, 1.0) - h / 2)) + 2
        x0, y0 = max(x - max(rx, 2), 0), max(y - max(ry, 2), 0)
        x1, y1 = min(x + w + max(rx, 2), intr.width), min(y + h + max(ry, 2), intr.height)
        crop = _window(g, x0, y0, x1, y1)
        # the region plus two pixels of wall, so a shadowed flank's jump in area counts half
        px0, py0 = max(x - 2, 0) - x0, max(y - 2, 0) - y0
        px1, py1 = min(x + w + 2, intr.width) - x0, min(y + h + 2, intr.height) - y0
        inside = np.zeros((py1 - py0, px1 - px0), bool)
        inside[y - y0 - py0 : y - y0 - py0 + h, x - x0 - px0 : x - x0 - px0 + w] = region.mask
        centroid_fn = footprint_centroid if params.centroid == "footprint" else mean_centroid
        ab = centroid_fn(crop.points_wall_mm[py0:py1, px0:px1], inside)
        g.candidates.append(Candidate(region, ab, crop))
    return g
