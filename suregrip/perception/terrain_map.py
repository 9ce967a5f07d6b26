"""Hand-eye terrain map: many depth frames with their camera poses fused into one world relief grid.

A single view cannot see the far flank of a steep hold; views from several poses can. Every valid
pixel of every frame is deprojected, moved to the world frame (docs/contracts.md §3: l = position + R h)
and binned into square cells of the wall plane (docs/contracts.md §4.7): row 0 is the top of the wall
(largest y), column 0 the left (smallest x), `origin_mm` is the world (x, y) of the centre of cell
[0, 0], relief is world z in mm (NaN where no view saw the cell).

Per cell all samples are reduced at once (cell_bins.bin_cells):

- a heightfield cell of a steep flank holds samples spread over cell * tan(slope) of height
  (3.7 mm per mm of cell on a 75° flank); they are all the same surface, so the cell keeps their
  median, the height at about the cell centre;
- when a column holds samples more than `band_mm` apart, the surface overhangs inside the cell
  (or a grazing ray saw a flank below a rim): the gripper's tips approach from +z and meet the
  top, so the cell keeps the median of the top cluster (samples within band_mm of the highest).

`views` counts the frames that put a sample in a cell; `spread_mm` is max - min of its samples.
Gaps of at most `fill_gap_cells` cells between seen cells of one row or column (the camera's
pixel pitch is coarser than the cell) are interpolated linearly, but only where the two ends are
no steeper apart than `max_fill_slope_deg` (a steeper jump is an occlusion edge: left unseen;
gap_fill.fill_gaps).
Such cells keep views = 0 with a finite relief.

`as_depth_frame` turns a map back into a depth frame of a virtual, almost orthographic camera
square to the wall far away, so the unchanged handhold pipeline runs on it. Pure: arrays in,
arrays out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from suregrip.errors import InputError
from suregrip.geometry import CameraPose, Intrinsics
from suregrip.perception.cell_bins import Grid, bin_cells
from suregrip.perception.gap_fill import fill_gaps
from suregrip.perception.world_points import WorldPoints, near_box, world_points

#: distance of the virtual camera that views a map (mm); lateral error <= half-width * relief / D
VIRTUAL_DISTANCE_MM = 1.0e5
#: a single view's map spans the wall it saw within this many times its median measured range
MAX_RANGE_FACTOR = 1.6
_Z_QUANTUM_MM = 1.0 / 64.0


@dataclass(frozen=True)
class DepthView:
    """One frame to fuse: raw depth (z16 counts, or float depth units; 0 / NaN = no depth)."""

    depth: np.ndarray
    intr: Intrinsics
    pose: CameraPose


@dataclass(frozen=True)
class TerrainMap:
    """World relief grid (docs/contracts.md §4.7)."""

    relief_mm: np.ndarray          # (rows, cols) float32, NaN = unseen
    views: np.ndarray              # (rows, cols) uint16, frames that saw the cell (0 = unseen or gap-filled)
    spread_mm: np.ndarray          # (rows, cols) float32, max - min of the cell's samples (NaN = no sample)
    origin_mm: tuple[float, float]  # world (x, y) of the centre of cell [0, 0] (top left)
    cell_mm: float = 1.0

    @property
    def shape(self) -> tuple[int, int]:
        return self.relief_mm.shape

    @property
    def x_mm(self) -> np.ndarray:
        """World x of each column's centre."""
        return self.origin_mm[0] + np.arange(self.shape[1]) * self.cell_mm

    @property
    def y_mm(self) -> np.ndarray:
        """World y of each row's centre (decreasing: row 0 is the top)."""
        return self.origin_mm[1] - np.arange(self.shape[0]) * self.cell_mm

    def cell_of(self, x_mm, y_mm) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) of the cells holding world points (may lie outside the grid)."""
        col = np.rint((np.asarray(x_mm, float) - self.origin_mm[0]) / self.cell_mm).astype(np.int64)
        row = np.rint((self.origin_mm[1] - np.asarray(y_mm, float)) / self.cell_mm).astype(np.int64)
        return row, col

    @property
    def seen(self) -> np.ndarray:
        return np.isfinite(self.relief_mm)

    def grid_json(self) -> dict:
        """The grid a detection on this map reports (`wall_map`, contracts §4.2): cell, origin, rows, cols."""
        return {"cell_mm": self.cell_mm, "origin_mm": [round(v, 2) for v in self.origin_mm],
                "rows": int(self.shape[0]), "cols": int(self.shape[1])}

    def summary(self) -> dict:
        seen = self.views > 0
        v = self.views[seen]
        return {
            "rows": int(self.shape[0]), "cols": int(self.shape[1]), "cell_mm": self.cell_mm,
            "origin_mm": [float(self.origin_mm[0]), float(self.origin_mm[1])],
            "cells_seen": int(seen.sum()), "cells_filled": int((self.seen & ~seen).sum()),
            "cells_unseen": int((~self.seen).sum()),
            "views_max": int(v.max()) if v.size else 0,
            "views_mean": round(float(v.mean()), 2) if v.size else 0.0,
            "cells_multi_view": int((self.views > 1).sum()),
        }

    def as_depth_frame(self, distance_mm: float = VIRTUAL_DISTANCE_MM) -> tuple[np.ndarray, Intrinsics, CameraPose]:
        """The map as a float32 depth frame (mm) of a near-orthographic camera square to the wall.

        One pixel is one cell at the wall (fx = fy = D / cell_mm), pixel (u, v) looks at cell
        [v, u], depth = D - relief, NaN where unseen (the pipeline counts those unobserved). The
        pinhole puts a point of relief r at pixel offset d from the centre back at d * cell * (1 - r/D)
        from the map centre: see `orthographic_error_mm`.
        """
        intr, pose = self.virtual_camera(distance_mm)
        depth = np.subtract(np.float32(distance_mm), self.relief_mm, dtype=np.float32)
        return depth, intr, pose

    def virtual_camera(self, distance_mm: float = VIRTUAL_DISTANCE_MM) -> tuple[Intrinsics, CameraPose]:
        """The intrinsics and camera-to-world pose of as_depth_frame's camera."""
        rows, cols = self.shape
        if rows < 8 or cols < 8:
            raise InputError(f"terrain map is {cols}x{rows} cells; at least 8x8 are needed to detect on it")
        if not np.isfinite(self.relief_mm).any():
            raise InputError("terrain map has no seen cell")
        d = float(distance_mm)
        ppx, ppy = (cols - 1) / 2.0, (rows - 1) / 2.0
        intr = Intrinsics(cols, rows, d / self.cell_mm, d / self.cell_mm, ppx, ppy, 0.001)
        x_c = self.origin_mm[0] + ppx * self.cell_mm
        y_c = self.origin_mm[1] - ppy * self.cell_mm
        return intr, CameraPose.square_to_wall(x_c, y_c, d)

    def orthographic_error_mm(self, distance_mm: float = VIRTUAL_DISTANCE_MM) -> float:
        """Largest lateral misplacement the virtual pinhole causes: half-diagonal * max |relief| / D."""
        r = np.nanmax(np.abs(self.relief_mm)) if self.seen.any() else 0.0
        half = 0.5 * self.cell_mm * math.hypot(self.shape[0] - 1, self.shape[1] - 1)
        return float(half * r / distance_mm)


def _world_points(view: DepthView) -> WorldPoints:
    """World x, y, z (float32) of every valid pixel, and its depth in mm (world_points.py)."""
    depth = np.asarray(view.depth)
    intr = view.intr
    if depth.ndim != 2 or depth.shape != (intr.height, intr.width):
        raise InputError(f"depth frame has shape {depth.shape} but its intrinsics say {intr.width}x{intr.height}")
    if depth.dtype.kind not in "iuf":
        raise InputError(f"depth frame has dtype {depth.dtype}; expected uint16 depth units")
    return world_points(depth, intr, view.pose)


def fuse_views(views: Sequence[DepthView | tuple], cell_mm: float = 1.0,
               bounds_mm: tuple[float, float, float, float] | None = None, band_mm: float | None = None,
               fill_gap_cells: int = 2, max_fill_slope_deg: float = 80.0,
               max_cells: int = 40_000_000) -> TerrainMap:
    """Fuse depth frames with camera-to-world poses into a TerrainMap.

    views: DepthView or (depth, intrinsics, pose) tuples. bounds_mm = (x_min, x_max, y_min, y_max)
    crops the map (default: everything seen). band_mm: how far apart a column's samples may be
    and still be one surface (default cell * tan(80°) + 4 mm of sensor noise).
    """
    if not np.isfinite(cell_mm) or cell_mm <= 0:
        raise InputError(f"terrain map: cell_mm = {cell_mm} must be a positive number")
    items = [v if isinstance(v, DepthView) else DepthView(*v) for v in views]
    if not items:
        raise InputError("terrain map: no frames to fuse")
    points = [_world_points(item)[:3] for item in items]
    return fuse_points(points, cell_mm, bounds_mm, band_mm, fill_gap_cells, max_fill_slope_deg, max_cells)


def _joined(parts: Sequence[np.ndarray]) -> np.ndarray:
    """The views' samples one after the other, contiguous (no copy for a single contiguous view)."""
    return np.ascontiguousarray(parts[0]) if len(parts) == 1 else np.concatenate(parts)


def fuse_points(points: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]], cell_mm: float = 1.0,
                bounds_mm: tuple[float, float, float, float] | None = None, band_mm: float | None = None,
                fill_gap_cells: int = 2, max_fill_slope_deg: float = 80.0,
                max_cells: int = 40_000_000) -> TerrainMap:
    """World points binned into a TerrainMap: per view (float32 x, y, z in mm; `views` counts views
    per cell); fuse_views' other arguments."""
    xs, ys, zs = ([p[k] for p in points] for k in range(3))
    if not np.isfinite(cell_mm) or cell_mm <= 0:
        raise InputError(f"terrain map: cell_mm = {cell_mm} must be a positive number")
    band = float(band_mm) if band_mm is not None else cell_mm * math.tan(math.radians(80.0)) + 4.0
    if sum(len(x) for x in xs) == 0:
        raise InputError("terrain map: no frame has a valid depth pixel")
    if bounds_mm is None:
        x_lo = min(float(x.min()) for x in xs if x.size)
        x_hi = max(float(x.max()) for x in xs if x.size)
        y_lo = min(float(y.min()) for y in ys if y.size)
        y_hi = max(float(y.max()) for y in ys if y.size)
    else:
        x_lo, x_hi, y_lo, y_hi = (float(b) for b in bounds_mm)
        if not (x_lo < x_hi and y_lo < y_hi):
            raise InputError(f"terrain map: bounds {bounds_mm} must be (x_min, x_max, y_min, y_max) with min < max")
    col0, row0 = round(x_lo / cell_mm), round(y_hi / cell_mm)     # cell [0, 0] on the world's grid of cells
    ox, oy = col0 * cell_mm, row0 * cell_mm
    cols = int(round((x_hi - ox) / cell_mm)) + 1
    rows = int(round((oy - y_lo) / cell_mm)) + 1
    if rows * cols > max_cells:
        raise InputError(f"terrain map would be {cols}x{rows} cells of {cell_mm} mm; give bounds or a larger cell")
    z_lo = min(float(z.min()) for z in zs if z.size)
    grid = Grid(col0, row0, np.float32(1.0 / cell_mm), rows, cols, np.float32(z_lo),
                np.float32(1.0 / _Z_QUANTUM_MM), int(round(band / _Z_QUANTUM_MM)), bounds_mm is None)
    view_starts = np.zeros(len(xs) + 1, np.int64)
    np.cumsum([len(x) for x in xs], out=view_starts[1:])
    med_q, spread_q, views = bin_cells(_joined(xs), _joined(ys), _joined(zs), view_starts, grid)
    relief = (z_lo + med_q * _Z_QUANTUM_MM).astype(np.float32)
    spread = (spread_q * _Z_QUANTUM_MM).astype(np.float32)
    relief = relief.reshape(rows, cols)
    if fill_gap_cells > 0:
        relief = fill_gaps(relief, fill_gap_cells, cell_mm * math.tan(math.radians(max_fill_slope_deg)))
    return TerrainMap(relief, views.reshape(rows, cols), spread.reshape(rows, cols), (float(ox), float(oy)),
                      float(cell_mm))


def view_cell_mm(view: DepthView) -> float:
    """A single view's map cell: the sensor's footprint where the optical axis meets the wall (the side
    of a square of one pixel's area there: a pixel's width times its length, stretched by 1 / cos of
    the view's tilt; at least 1 mm, in 0.5 mm steps), so the grid neither drops nor invents detail."""
    axis_world = view.pose.rotation[:, 2]
    height = float(view.pose.position_mm[2])
    along = -float(axis_world[2])
    if along > 1e-6 and height > 0:
        pixel = height / along / math.sqrt(along) / view.intr.fx
    else:
        pixel = abs(height) / view.intr.fx
    return max(1.0, 0.5 * round(2.0 * pixel))


@dataclass(frozen=True)
class ViewSamples:
    """A posed frame's valid pixels as world points (float32 mm), and the box (x_min, x_max, y_min,
    y_max) of those within max_range_factor times the median measured range."""

    x_mm: np.ndarray
    y_mm: np.ndarray
    z_mm: np.ndarray
    bounds_mm: tuple[float, float, float, float]


def view_samples(view: DepthView, max_range_factor: float = MAX_RANGE_FACTOR) -> ViewSamples:
    """The world points of a frame, and how far its map should reach: an oblique camera also sees the
    wall far up, where a pixel covers centimetres."""
    pts = _world_points(view)
    if pts.x_mm.size == 0:
        raise InputError("depth frame has no valid pixels (all zero or NaN)")
    limit = np.float32(max_range_factor) * np.median(pts.depth_mm[::4])     # a sample's median is as good
    return ViewSamples(pts.x_mm, pts.y_mm, pts.z_mm, near_box(pts, limit))


def samples_map(samples: ViewSamples, cell_mm: float, bounds_mm: tuple[float, float, float, float] | None = None,
                stride: int = 1) -> TerrainMap:
    """A view's samples binned into a map of cell_mm over their box, or over its part inside
    bounds_mm; stride: every stride-th sample only (a coarse map needs fewer). The grid's cells sit
    on multiples of cell_mm, so a map of a part has the very cells of the whole's there."""
    x0, x1, y0, y1 = samples.bounds_mm
    if bounds_mm is not None:
        b = (max(x0, bounds_mm[0]), min(x1, bounds_mm[1]), max(y0, bounds_mm[2]), min(y1, bounds_mm[3]))
        if b[0] < b[1] and b[2] < b[3]:
            x0, x1, y0, y1 = b
    pick = slice(None, None, max(int(stride), 1))
    return fuse_points([(samples.x_mm[pick], samples.y_mm[pick], samples.z_mm[pick])], cell_mm=cell_mm,
                       bounds_mm=(x0, x1, y0, y1))


def single_view_map(view: DepthView, cell_mm: float | None = None,
                    max_range_factor: float = MAX_RANGE_FACTOR) -> TerrainMap:
    """One posed frame as a wall map: relief above the pose's wall (world z = 0) on a regular grid,
    NaN where no ray reached (hidden flanks, occlusion shadows).

    The grid spans what the camera saw within max_range_factor times the median measured range
    (view_samples).
    """
    cell = view_cell_mm(view) if cell_mm is None else cell_mm
    return samples_map(view_samples(view, max_range_factor), cell)


def proud_bounds_mm(coarse: TerrainMap, min_height_mm: float,
                    pad_mm: float) -> tuple[float, float, float, float] | None:
    """The box (x_min, x_max, y_min, y_max) around every part of a coarse map that stands
    min_height_mm above its dominant level (the mode of its relief in 1 mm bins: the wall), grown by
    pad_mm; None when nothing does."""
    relief = coarse.relief_mm
    seen = relief[np.isfinite(relief)]
    if seen.size == 0:
        return None
    q = np.floor(seen + 0.5).astype(np.int64)
    wall = float(q.min() + np.argmax(np.bincount(q - q.min())))
    proud = (relief >= np.float32(wall + min_height_mm)).astype(np.uint8)      # NaN: not proud
    col, row, w, h = cv2.boundingRect(proud)
    if w == 0:
        return None
    xs, ys = coarse.x_mm, coarse.y_mm
    return (float(xs[col]) - pad_mm, float(xs[col + w - 1]) + pad_mm,
            float(ys[row + h - 1]) - pad_mm, float(ys[row]) + pad_mm)
