"""A frame's points in the wall frame, from its hole-filled depth: WallRays.

The frame is converted and hole-filled once (not per window). Every wall coordinate is linear in
the camera point, and the camera point is depth times a per-pixel ray, so coordinate_i =
z * T_i(u, v) - k_i with T_i the sum of a column table and a row table, cached per camera and pose.
Each stage evaluates only the coordinates it needs, over the box around all windows (shared by the
centroids and the band tests of overlapping holds).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import cv2
import numpy as np

from suregrip.geometry import Intrinsics
from suregrip.perception.band_bins import BandPoints, RowCuts
from suregrip.perception.fill import hole_fill_values
from suregrip.perception.wall import WallFrame


@dataclass
class Crop:
    """Wall-frame points of an image window, with which of them the camera really measured."""

    x0: int
    y0: int
    points_wall_mm: np.ndarray   # (h, w, 3)
    observed: np.ndarray         # (h, w) bool


@lru_cache(maxsize=16)
def _ray_tables(intr: Intrinsics, matrix: tuple[float, ...]) -> tuple[tuple[np.ndarray | None, ...], ...]:
    """Per wall axis i, (column table (H,), row table (W,)) with T_i[v, u] = col[v] + row[u].

    float32; a part that is zero everywhere is None (the axis does not depend on the image row,
    or column), and at least the row table is kept.
    Cached: the intrinsics and the wall axes (fixed by the pose in 'mode') repeat frame after frame.
    """
    m = np.asarray(matrix, dtype=np.float64).reshape(3, 3)
    ru = (np.arange(intr.width, dtype=np.float64) - intr.ppx) / intr.fx
    rv = (np.arange(intr.height, dtype=np.float64) - intr.ppy) / intr.fy
    out = []
    for i in range(3):
        col = (m[i, 1] * rv).astype(np.float32)
        row = (m[i, 0] * ru + m[i, 2]).astype(np.float32)
        col.flags.writeable = row.flags.writeable = False
        keep_row = row.any() or not col.any()
        out.append((col if col.any() else None, row if keep_row else None))
    return tuple(out)


@lru_cache(maxsize=8)
def _full_table(intr: Intrinsics, matrix: tuple[float, ...], axis: int) -> np.ndarray:
    """T_axis as a whole (H, W) float32 image (read-only), the sum _ray_tables' parts stand for.

    On a window narrower than the frame (a strided view) cv2.multiply by this table takes half the
    time of numpy's broadcast of a row or column; same products.
    """
    col, row = _ray_tables(intr, matrix)[axis]
    shape = (intr.height, intr.width)
    if col is None:
        out = np.ascontiguousarray(np.broadcast_to(row[None, :], shape))
    elif row is None:
        out = np.ascontiguousarray(np.broadcast_to(col[:, None], shape))
    else:
        out = col[:, None] + row[None, :]
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class WallRays:
    """Hole-filled depth of a frame and the tables that turn it into wall-frame coordinates."""

    raw: np.ndarray              # (H, W) the frame as given: what the camera measured
    z_mm: np.ndarray             # (H, W) float32, holes filled (wall depth where nothing to fill from)
    tables: tuple                # per axis (col (H,), row (W,)), see _ray_tables
    offsets_mm: np.ndarray       # (3,) k_i = M_i . origin
    relief_table: np.float32 | None = None   # T_h when it is the same for every pixel
    # wall='local': (H, W) float32 height of the local wall in the frame's relief; relief is then
    # measured above it (h_mm, crop), so the fit and min_height_mm see the wall behind each hold
    wall_h_mm: np.ndarray | None = field(default=None, repr=False)
    matrix: np.ndarray | None = field(default=None, repr=False)     # wall axes (rows e_x, e_y, e_z)
    intr: Intrinsics | None = field(default=None, repr=False)
    # x0, y0, x1, y1: the box around every window; z_mm is filled and a_mm, b_mm, h_mm defined inside it
    span: tuple[int, int, int, int] | None = None
    measured: np.ndarray | None = field(default=None, repr=False)   # (H, W) bool, see `observed`

    @classmethod
    def build(cls, raw: np.ndarray, intr: Intrinsics, frame: WallFrame, wall_depth_mm: float,
              windows: list[tuple[int, int, int, int]] | None = None,
              wall_h_mm: np.ndarray | None = None, z_mm: np.ndarray | None = None) -> WallRays:
        """Depth in mm over the whole frame, hole-filled inside the windows (x0, y0, x1, y1), or
        everywhere if None.

        Outside the windows a hole may stay 0. The fill is the whole frame's either way (see
        fill.py), so which windows were asked for never changes a value. Where there is nothing
        to fill from, a hole takes the wall: wall_depth_mm, or the local wall when wall_h_mm is
        given (only with a frame square to the camera, whose relief is wall_depth_mm - z).
        z_mm: the frame already in float32 mm (raw * depth scale), if the caller has it; it is
        hole-filled in place.
        """
        scale = np.float32(intr.depth_scale_mm)
        height, width = raw.shape
        z = z_mm
        if z is None:
            z = raw.astype(np.float32)
            if scale != 1:
                z *= scale
        # the holes; a frame in mm handed in is 0 exactly where raw is not a measurement (one pass
        # instead of a float frame's three)
        measured = _measured(raw) if z_mm is None else z > 0
        span = (0, 0, width, height)
        if windows is None:
            holes = np.flatnonzero(~measured)
        else:     # the windows' holes: only their bounding box can hold any
            span = (min(w[0] for w in windows), min(w[1] for w in windows),
                    max(w[2] for w in windows), max(w[3] for w in windows))
            sx0, sy0, sx1, sy1 = span
            inside = np.zeros((sy1 - sy0, sx1 - sx0), bool)
            for x0, y0, x1, y1 in windows:
                inside[y0 - sy0 : y1 - sy0, x0 - sx0 : x1 - sx0] = True
            inside &= ~measured[sy0:sy1, sx0:sx1]
            r, c = np.divmod(np.flatnonzero(inside), sx1 - sx0)
            holes = (r + sy0) * width + (c + sx0)
        if holes.size:
            z_flat = z.reshape(-1)
            values = hole_fill_values(raw.reshape(-1), holes, raw.shape, float(scale), measured.reshape(-1))
            lost = np.isnan(values)
            if wall_h_mm is None:
                values[lost] = wall_depth_mm
            elif lost.any():
                values[lost] = wall_depth_mm - wall_h_mm.reshape(-1).take(holes[lost])
            z_flat[holes] = values
        m = frame.matrix
        tables = _ray_tables(intr, tuple(m.ravel().tolist()))
        col, row = tables[2]
        const = row[0] if col is None and row.min() == row.max() else None    # row is kept when col is None
        return cls(raw, z, tables, m @ frame.origin, const, wall_h_mm, m, intr, span, measured)

    @property
    def _span(self) -> tuple[int, int, int, int]:
        return self.span or (0, 0, self.z_mm.shape[1], self.z_mm.shape[0])

    def _over_span(self, axis: int) -> np.ndarray:
        """(H, W) wall coordinate `axis`, computed over the span only (undefined outside it)."""
        x0, y0, x1, y1 = self._span
        if (x0, y0, x1, y1) == (0, 0, self.z_mm.shape[1], self.z_mm.shape[0]):
            return self.coordinate(axis, 0, y1, 0, x1)
        out = np.empty(self.z_mm.shape, np.float32)
        self.coordinate(axis, y0, y1, x0, x1, out=out[y0:y1, x0:x1])
        return out

    @cached_property
    def a_mm(self) -> np.ndarray:
        """(H, W) float32 wall coordinate a (right) over the span: one pass, shared by all holds."""
        return self._over_span(0)

    @cached_property
    def b_mm(self) -> np.ndarray:
        """(H, W) float32 wall coordinate b (up) over the span."""
        return self._over_span(1)

    def pixel_boxes(self, corners_ab_mm: np.ndarray, z_lo_mm: np.ndarray, z_hi_mm: np.ndarray) -> np.ndarray | None:
        """(n, m, 4) int pixel bounds x0, y0, x1, y1 (exclusive, unclipped) of the pixels whose point
        lies in the convex hull of the wall positions corners_ab_mm (n, m, K, 2) at a depth within
        [z_lo[i], z_hi[i]] of item i.

        Only for a wall square to the camera (None otherwise): there a pixel's (a, b) is z times a
        rotation of its normalised ray, so a hull's image scales with 1/z and its extremes lie at
        the ends of the depth range.
        """
        m = self.matrix
        z_lo = np.asarray(z_lo_mm, dtype=np.float64)
        if m is None or self.intr is None or m[0, 2] != 0 or m[1, 2] != 0 or not (z_lo > 0).all():
            return None
        ray = (np.asarray(corners_ab_mm, dtype=np.float64) + self.offsets_mm[:2]) @ m[:2, :2]   # R2^T (w + k)
        # scaling by 1/z > 0 keeps the order (and so does rounding): each bound is the extreme corner
        # at one end of the depth range
        r_lo, r_hi = ray.min(axis=-2), ray.max(axis=-2)                                      # (n, m, 2)
        inv_near = (1.0 / z_lo)[:, None, None]
        inv_far = (1.0 / np.asarray(z_hi_mm, dtype=np.float64))[:, None, None]
        lo = np.minimum(r_lo * inv_near, r_lo * inv_far)
        hi = np.maximum(r_hi * inv_near, r_hi * inv_far)
        i = self.intr
        f, pp = np.array([i.fx, i.fy]), np.array([i.ppx, i.ppy])
        lo *= f
        lo += pp
        hi *= f
        hi += pp
        # one pixel of slack against rounding; exclusive upper bounds
        return np.concatenate([np.floor(lo) - 1, np.ceil(hi) + 2], axis=-1).astype(np.int64)

    @property
    def observed(self) -> np.ndarray:
        """(H, W) bool: the camera measured the pixel (not hole-filled)."""
        return _measured(self.raw) if self.measured is None else self.measured

    def row_cuts(self) -> RowCuts:
        """How the sections may bound each row's band pixels: only on a wall square to the camera
        (a and b then do not depend on the ray's third component)."""
        m, i = self.matrix, self.intr
        if m is None or i is None or m[0, 2] != 0 or m[1, 2] != 0:
            return RowCuts(np.zeros(10), False)
        return RowCuts(np.array([m[0, 0], m[0, 1], m[1, 0], m[1, 1], self.offsets_mm[0], self.offsets_mm[1],
                                 i.fx, i.fy, i.ppx, i.ppy], np.float64), True)

    @cached_property
    def h_mm(self) -> np.ndarray:
        """(H, W) float32 relief over the span (above the local wall when there is one), hole-filled
        pixels included."""
        h = self._over_span(2)
        if self.wall_h_mm is not None:
            x0, y0, x1, y1 = self._span
            np.subtract(h[y0:y1, x0:x1], self.wall_h_mm[y0:y1, x0:x1], out=h[y0:y1, x0:x1])
        return h

    def band_points(self) -> BandPoints:
        """The sections' view of the frame: wall coordinates, relief and what the camera measured."""
        return BandPoints(self.a_mm, self.b_mm, self.h_mm, self.observed)

    def table(self, axis: int, y0: int, y1: int, x0: int, x1: int) -> np.ndarray:
        """T_axis over a window, broadcastable to (y1 - y0, x1 - x0); 1-D parts stay 1-D."""
        col, row = self.tables[axis]
        if col is None:
            return row[None, x0:x1]
        if row is None:
            return col[y0:y1, None]
        return col[y0:y1, None] + row[None, x0:x1]

    def coordinate(self, axis: int, y0: int, y1: int, x0: int, x1: int, shift_mm: float = 0.0,
                   out: np.ndarray | None = None) -> np.ndarray:
        """Wall coordinate `axis` minus shift_mm over a window, float32 (h, w) (into out if given)."""
        if self.intr is None or self.matrix is None or (x0, x1) == (0, self.z_mm.shape[1]):
            # whole rows are contiguous: there numpy's broadcast is as fast and reads less
            out = np.multiply(self.z_mm[y0:y1, x0:x1], self.table(axis, y0, y1, x0, x1), out=out)
        else:
            table = _full_table(self.intr, tuple(self.matrix.ravel().tolist()), axis)
            out = cv2.multiply(self.z_mm[y0:y1, x0:x1], table[y0:y1, x0:x1], dst=out)
        k = self.offsets_mm[axis] + shift_mm
        if k != 0:
            cv2.subtract(out, float(np.float32(k)), dst=out)
        return out

    def crop(self, x0: int, y0: int, x1: int, y1: int) -> Crop:
        """Wall-frame points of a window; the relief is above the local wall when there is one."""
        pts = np.stack([self.coordinate(i, y0, y1, x0, x1) for i in range(3)], axis=-1)
        if self.wall_h_mm is not None:
            pts[..., 2] -= self.wall_h_mm[y0:y1, x0:x1]
        return Crop(x0, y0, pts, _measured(self.raw[y0:y1, x0:x1]))


def _measured(raw: np.ndarray) -> np.ndarray:
    """Pixels with a depth: > 0 counts, or finite and > 0 for float frames."""
    if raw.dtype.kind in "iu":
        return raw > 0
    return np.isfinite(raw) & (raw > 0)
