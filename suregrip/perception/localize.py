"""Where a handhold is: the centroid of its footprint on the wall.

Every pixel of the region is weighted by the wall area its surface patch covers, the Jacobian of
pixel -> wall coordinates. The paper's plain mean of points over-weights the flank facing the camera
(it fills more pixels), which pulls an off-axis hold towards the image centre; it stays as 'mean'.
"""

from __future__ import annotations

import cv2
import numpy as np


def _doubled_gradients(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Twice (d/du, d/dv) as np.gradient gives them: central differences, one-sided on the edges.

    Doubled so the interior is one subtraction of two shifted views (exact; halving is left to the
    caller, or cancels in a weighted mean). Several times faster than cv2.Sobel's 1x3 kernel, whose
    column pass is the slow one.
    """
    if min(f.shape) < 2:
        raise ValueError("footprint centroid: the window must be at least 2 x 2 pixels")
    d_u, d_v = np.empty_like(f), np.empty_like(f)
    if f.shape[1] > 2:
        cv2.subtract(f[:, 2:], f[:, :-2], dst=d_u[:, 1:-1])
    if f.shape[0] > 2:
        cv2.subtract(f[2:], f[:-2], dst=d_v[1:-1])
    # the edges one-sided, doubled like the interior
    np.subtract(f[:, 1], f[:, 0], out=d_u[:, 0])
    np.subtract(f[:, -1], f[:, -2], out=d_u[:, -1])
    np.subtract(f[1], f[0], out=d_v[0])
    np.subtract(f[-1], f[-2], out=d_v[-1])
    for edge in (d_u[:, 0], d_u[:, -1], d_v[0], d_v[-1]):
        edge *= 2
    return d_u, d_v


def footprint_centroid_ab(a_mm: np.ndarray, b_mm: np.ndarray, inside: np.ndarray,
                          exact_edges: bool | None = None) -> np.ndarray:
    """Area-weighted centroid (a, b) of the pixels inside, from the two wall coordinates as (h, w) arrays.

    exact_edges: whether the region may touch the window's edge (None: look). When it does not,
    only interior pixels carry weight, and there np.gradient is a plain central difference: the
    doubled differences of four slices give 4x the area everywhere (as _doubled_gradients does on
    the edges too), which the weighted mean cancels exactly.
    """
    inside = np.asarray(inside, dtype=bool)
    if exact_edges is None:
        exact_edges = bool(inside[0].any() or inside[-1].any() or inside[:, 0].any() or inside[:, -1].any())
    dtype = np.result_type(a_mm.dtype, np.float32)
    a = np.asarray(a_mm, dtype=dtype)
    b = np.asarray(b_mm, dtype=dtype)
    if exact_edges or min(a.shape) < 3:
        a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
        a_u, a_v = _doubled_gradients(a)
        b_u, b_v = _doubled_gradients(b)
        a_in, b_in, weight = a, b, inside
    else:
        # cv2.subtract of two views: the same differences as numpy's, in about two thirds the time
        a_u, a_v = cv2.subtract(a[1:-1, 2:], a[1:-1, :-2]), cv2.subtract(a[2:, 1:-1], a[:-2, 1:-1])
        b_u, b_v = cv2.subtract(b[1:-1, 2:], b[1:-1, :-2]), cv2.subtract(b[2:, 1:-1], b[:-2, 1:-1])
        a_in, b_in, weight = a[1:-1, 1:-1], b[1:-1, 1:-1], inside[1:-1, 1:-1]
    area = cv2.multiply(a_u, b_v, dst=b_v)
    area = cv2.absdiff(area, cv2.multiply(a_v, b_u, dst=b_u), dst=area)
    return weighted_centroid_ab(area, a_in, b_in, weight)


def pixel_areas(a_mm: np.ndarray, b_mm: np.ndarray) -> np.ndarray:
    """Wall area of every pixel's surface patch over a whole image (np.gradient's differences).

    For many holds at once: one pass per derivative over the frame instead of one per hold. Only
    the image's own edges are one-sided, so a region whose box stops short of them gets the same
    areas as footprint_centroid_ab computes in its box.
    """
    a_u, a_v = _doubled_gradients(a_mm)
    b_u, b_v = _doubled_gradients(b_mm)
    # a quarter of the doubled differences' products (exact: a power of two)
    area = cv2.multiply(a_u, b_v, scale=0.25)
    return cv2.absdiff(area, cv2.multiply(a_v, b_u, dst=a_u, scale=0.25), dst=area)


def weighted_centroid_ab(area: np.ndarray, a_mm: np.ndarray, b_mm: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """footprint_centroid_ab from precomputed pixel areas (pixel_areas) over the same box."""
    w = np.multiply(area, inside)
    total = w.sum()
    if total <= 0:
        return mean_centroid_ab(a_mm, b_mm, inside)
    return np.array([np.vdot(w, a_mm) / total, np.vdot(w, b_mm) / total])


def mean_centroid_ab(a_mm: np.ndarray, b_mm: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """The paper's centroid: the plain mean of the region's points (wall coordinates as (h, w) arrays)."""
    return np.array([a_mm[inside].mean(), b_mm[inside].mean()])

