"""Where a handhold is: the centroid of its footprint on the wall.

Every pixel of the region is weighted by the wall area its surface patch covers, the Jacobian of
pixel -> wall coordinates. The paper's plain mean of points over-weights the flank facing the camera
(it fills more pixels), which pulls an off-axis hold towards the image centre; it stays as 'mean'.
"""

from __future__ import annotations

import cv2
import numpy as np


def _gradients(f: np.ndarray, exact_edges: bool) -> tuple[np.ndarray, np.ndarray]:
    """(d/du, d/dv) as np.gradient gives them: central differences, one-sided on the image edges.

    cv2.Sobel with its 1x3 kernel and scale 1/2 is the same central difference in one pass; its
    replicated border halves the edge values, so those are redone only when they matter.
    """
    if min(f.shape) < 2:
        raise ValueError("footprint centroid: the window must be at least 2 x 2 pixels")
    border = cv2.BORDER_REPLICATE | cv2.BORDER_ISOLATED      # f may be a view into a larger window
    d_u = cv2.Sobel(f, -1, 1, 0, ksize=1, scale=0.5, borderType=border)
    d_v = cv2.Sobel(f, -1, 0, 1, ksize=1, scale=0.5, borderType=border)
    if exact_edges:
        np.subtract(f[:, 1], f[:, 0], out=d_u[:, 0])
        np.subtract(f[:, -1], f[:, -2], out=d_u[:, -1])
        np.subtract(f[1], f[0], out=d_v[0])
        np.subtract(f[-1], f[-2], out=d_v[-1])
    return d_u, d_v


def footprint_centroid_ab(a_mm: np.ndarray, b_mm: np.ndarray, inside: np.ndarray,
                          exact_edges: bool | None = None) -> np.ndarray:
    """Area-weighted centroid (a, b) of the pixels inside, from the two wall coordinates as (h, w) arrays.

    exact_edges: whether the region may touch the window's edge (None: look). When it does not,
    only interior pixels carry weight, and there np.gradient is a plain central difference: the
    doubled differences of four slices give 4x the area everywhere, which the weighted mean
    cancels exactly.
    """
    inside = np.asarray(inside, dtype=bool)
    if exact_edges is None:
        exact_edges = bool(inside[0].any() or inside[-1].any() or inside[:, 0].any() or inside[:, -1].any())
    dtype = np.result_type(a_mm.dtype, np.float32)
    a = np.asarray(a_mm, dtype=dtype)
    b = np.asarray(b_mm, dtype=dtype)
    if exact_edges or min(a.shape) < 3:
        a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
        a_u, a_v = _gradients(a, True)
        b_u, b_v = _gradients(b, True)
        a_in, b_in, weight = a, b, inside
    else:
        a_u, a_v = a[1:-1, 2:] - a[1:-1, :-2], a[2:, 1:-1] - a[:-2, 1:-1]
        b_u, b_v = b[1:-1, 2:] - b[1:-1, :-2], b[2:, 1:-1] - b[:-2, 1:-1]
        a_in, b_in, weight = a[1:-1, 1:-1], b[1:-1, 1:-1], inside[1:-1, 1:-1]
    area = cv2.absdiff(cv2.multiply(a_u, b_v), cv2.multiply(a_v, b_u))
    return weighted_centroid_ab(area, a_in, b_in, weight)


def pixel_areas(a_mm: np.ndarray, b_mm: np.ndarray) -> np.ndarray:
    """Wall area of every pixel's surface patch over a whole image (np.gradient's differences).

    For many holds at once: one pass per derivative over the frame instead of one per hold. Only
    the image's own edges are one-sided, so a region whose box stops short of them gets the same
    areas as footprint_centroid_ab computes in its box.
    """
    a, b = np.ascontiguousarray(a_mm), np.ascontiguousarray(b_mm)
    a_u, a_v = _gradients(a, True)
    b_u, b_v = _gradients(b, True)
    return cv2.absdiff(cv2.multiply(a_u, b_v), cv2.multiply(a_v, b_u))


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

