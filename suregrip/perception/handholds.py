"""Depth image -> handhold candidates: wall, mask, regions, filled depth, wall-frame points, centroids."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from suregrip.errors import InputError
from suregrip.geometry import CameraPose, Intrinsics, deproject
from suregrip.perception.fill import fill_holes
from suregrip.perception.localize import footprint_centroid, mean_centroid
from suregrip.perception.mask import Region, candidate_mask, find_regions
from suregrip.perception.wall import WallFrame, WallPlane, fit_wall_plane, wall_depth_mode_mm


@dataclass(frozen=True)
class DetectParams:
    """Every size in the pipeline; the defaults are the paper's where it gives one."""

    wall: Literal["mode", "plane"] = "mode"
    margin_mm: float = 4.0             # 0 reproduces eq. (5)
    median_ksize: int = 5
    close_ksize: int = 9
    min_area_px: int = 200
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
    z_mm: np.ndarray             # float32 depth in mm, 0 where invalid
    valid: np.ndarray
    intr: Intrinsics
    plane: WallPlane
    frame: WallFrame
    wall_depth_mm: float
    candidates: list[Candidate] = field(default_factory=list)


def depth_to_mm(depth_raw: np.ndarray, intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Raw z16 to float mm, with the valid-pixel mask; rejects frames that cannot be depth."""
    d = np.asarray(depth_raw)
    if d.ndim != 2:
        raise InputError(f"depth frame must be a 2-D image, got shape {d.shape}")
    if d.shape != (intr.height, intr.width):
        raise InputError(
            f"depth frame is {d.shape[1]}x{d.shape[0]} but the intrinsics say {intr.width}x{intr.height}"
        )
    if not (np.issubdtype(d.dtype, np.integer) or np.issubdtype(d.dtype, np.floating)):
        raise InputError(f"depth frame has dtype {d.dtype}; expected uint16 depth units")
    z = d.astype(np.float32) * np.float32(intr.depth_scale_mm)
    valid = np.isfinite(z) & (z > 0)
    if not valid.any():
        raise InputError("depth frame has no valid pixels (all zero or NaN)")
    return np.where(valid, z, 0).astype(np.float32), valid


def _window_points(g: FrameGeometry, x0: int, y0: int, x1: int, y1: int) -> Crop:
    z = g.z_mm[y0:y1, x0:x1]
    valid = g.valid[y0:y1, x0:x1]
    zf = fill_holes(z, valid)
    zf = np.where(np.isfinite(zf), zf, g.wall_depth_mm).astype(np.float64)
    vv, uu = np.mgrid[y0:y1, x0:x1]
    pts = deproject(uu.astype(np.float64), vv.astype(np.float64), zf, g.intr)
    return Crop(x0, y0, g.frame.to_wall(pts), valid)


def analyse_frame(depth_raw: np.ndarray, intr: Intrinsics, params: DetectParams, reach_mm: float,
                  pose: CameraPose | None = None) -> FrameGeometry:
    """Everything about a frame that does not depend on the gripper's fingers."""
    z, valid = depth_to_mm(depth_raw, intr)
    up_camera = pose.rotation.T @ np.array([0.0, 1.0, 0.0]) if pose is not None else np.array([0.0, -1.0, 0.0])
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
    frame = WallFrame.from_plane(plane, up_camera)
    g = FrameGeometry(z, valid, intr, plane, frame, float(d_w))
    mask = candidate_mask(relief, params.margin_mm, params.median_ksize, params.close_ksize)
    for region in find_regions(mask, params.min_area_px):
        x, y, w, h = region.box
        # two pixels of wall around the region, so the area of a shadowed flank's jump counts half
        px0, py0 = max(x - 2, 0), max(y - 2, 0)
        px1, py1 = min(x + w + 2, intr.width), min(y + h + 2, intr.height)
        inner = _window_points(g, px0, py0, px1, py1)
        inside = np.zeros((py1 - py0, px1 - px0), bool)
        inside[y - py0 : y - py0 + h, x - px0 : x - px0 + w] = region.mask
        centroid_fn = footprint_centroid if params.centroid == "footprint" else mean_centroid
        ab = centroid_fn(inner.points_wall_mm, inside)
        zin = z[y : y + h, x : x + w][region.mask & valid[y : y + h, x : x + w]]
        z_near = float(zin.min()) if zin.size else d_w
        reach_px_x = (reach_mm + params.reach_margin_mm) * intr.fx / max(z_near, 1.0)
        reach_px_y = (reach_mm + params.reach_margin_mm) * intr.fy / max(z_near, 1.0)
        # centre of the window: the centroid projected at the wall
        c_cam = frame.to_camera(np.array([ab[0], ab[1], 0.0]))
        cu = c_cam[0] / c_cam[2] * intr.fx + intr.ppx
        cv = c_cam[1] / c_cam[2] * intr.fy + intr.ppy
        x0 = max(int(np.floor(min(cu - reach_px_x, x))), 0)
        x1 = min(int(np.ceil(max(cu + reach_px_x, x + w))), intr.width)
        y0 = max(int(np.floor(min(cv - reach_px_y, y))), 0)
        y1 = min(int(np.ceil(max(cv + reach_px_y, y + h))), intr.height)
        g.candidates.append(Candidate(region, ab, _window_points(g, x0, y0, x1, y1)))
    return g
