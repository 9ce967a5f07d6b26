"""A posed depth frame's measured pixels as world points: l = position + z * R ray(u, v).

The rotated ray of pixel (u, v) is, per world axis i, a column part col_i[v] plus a row part
row_i[u] (the intrinsics are linear in u and v), so a point is three float32 multiply-adds.
`world_points` does that in one compiled pass over the frame, keeping only the measured pixels
(row-major); `world_points_numpy` is its plain numpy twin (whole-frame ray images, boolean
selections), which the tests hold it to bit for bit. `near_box` is the box of the points within
a range, which says how far a view's map should reach.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numba import njit

from suregrip.geometry import CameraPose, Intrinsics


class WorldPoints(NamedTuple):
    """World x, y, z (float32 mm) of a frame's measured pixels, row-major, and each one's depth."""

    x_mm: np.ndarray
    y_mm: np.ndarray
    z_mm: np.ndarray
    depth_mm: np.ndarray


@lru_cache(maxsize=16)
def _ray_parts(intr: Intrinsics, rot: tuple[float, ...]) -> tuple[np.ndarray, ...]:
    """Six float32 arrays, per world axis i: column part (H,) and row part (W,), with
    (R ray(u, v))_i = col_i[v] + row_i[u]; cached (a rig's camera and a map's pose repeat)."""
    m = np.asarray(rot, float).reshape(3, 3)
    ru = (np.arange(intr.width, dtype=np.float64) - intr.ppx) / intr.fx
    rv = (np.arange(intr.height, dtype=np.float64) - intr.ppy) / intr.fy
    out = []
    for i in range(3):
        out.append((m[i, 1] * rv).astype(np.float32))
        out.append((m[i, 0] * ru + m[i, 2]).astype(np.float32))
    for part in out:
        part.flags.writeable = False
    return tuple(out)


def _inputs(depth: np.ndarray, intr: Intrinsics, pose: CameraPose) -> tuple:
    parts = _ray_parts(intr, tuple(pose.rotation.ravel().tolist()))
    position = np.asarray(pose.position_mm, np.float64).astype(np.float32)
    return parts, position, np.float32(intr.depth_scale_mm)


def world_points_numpy(depth: np.ndarray, intr: Intrinsics, pose: CameraPose) -> WorldPoints:
    """world_points in whole-frame numpy arithmetic."""
    parts, position, scale = _inputs(depth, intr, pose)
    z = depth.astype(np.float32)
    valid = z > 0 if depth.dtype.kind in "iu" else np.isfinite(z) & (z > 0)
    z = z[valid]
    z *= scale
    xyz = []
    for i in range(3):
        ray = (parts[2 * i][:, None] + parts[2 * i + 1][None, :])[valid]
        ray *= z
        ray += position[i]
        xyz.append(ray)
    return WorldPoints(xyz[0], xyz[1], xyz[2], z)


@njit(cache=True, nogil=True)
def _deproject(depth: np.ndarray, parts: tuple, position: np.ndarray, scale: np.float32) -> tuple:
    """world_points_numpy's arithmetic per measured pixel (float32 throughout), in one pass; parts:
    _ray_parts' six tables."""
    c0, r0, c1, r1, c2, r2 = parts
    h, w = depth.shape
    n = 0
    for v in range(h):
        for u in range(w):
            d = np.float32(depth[v, u])
            n += d > 0 and np.isfinite(d)
    x = np.empty(n, np.float32)
    y = np.empty(n, np.float32)
    z = np.empty(n, np.float32)
    rng = np.empty(n, np.float32)
    k = 0
    for v in range(h):
        for u in range(w):
            d = np.float32(depth[v, u])
            if not (d > 0 and np.isfinite(d)):
                continue
            d = d * scale
            x[k] = (c0[v] + r0[u]) * d + position[0]
            y[k] = (c1[v] + r1[u]) * d + position[1]
            z[k] = (c2[v] + r2[u]) * d + position[2]
            rng[k] = d
            k += 1
    return x, y, z, rng


def world_points(depth: np.ndarray, intr: Intrinsics, pose: CameraPose) -> WorldPoints:
    """The measured pixels (depth > 0 and finite, in depth units) of an (H, W) frame as world points."""
    parts, position, scale = _inputs(depth, intr, pose)
    return WorldPoints(*_deproject(depth, parts, position, scale))


@njit(cache=True, nogil=True)
def _box_within(x: np.ndarray, y: np.ndarray, rng: np.ndarray, limit: np.float32) -> tuple:
    x_lo, x_hi, y_lo, y_hi = np.inf, -np.inf, np.inf, -np.inf
    for i in range(x.size):
        if rng[i] <= limit:
            x_lo, x_hi = min(x_lo, x[i]), max(x_hi, x[i])
            y_lo, y_hi = min(y_lo, y[i]), max(y_hi, y[i])
    return x_lo, x_hi, y_lo, y_hi


def near_box(points: WorldPoints, max_range_mm: float) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the points at most max_range_mm from the camera (along its
    axis); infinite bounds when none is."""
    return tuple(float(v) for v in _box_within(points.x_mm, points.y_mm, points.depth_mm,
                                               np.float32(max_range_mm)))
