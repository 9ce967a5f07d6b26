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
    """footprint_centroid from the two wall coordinates as separate (h, w) arrays.

    exact_edges: whether the region may touch the window's edge (None: look).
    """
    dtype = np.result_type(a_mm.dtype, np.float32)
    a = a_mm if a_mm.dtype == dtype and a_mm.strides[-1] == dtype.itemsize else np.ascontiguousarray(a_mm, dtype)
    b = b_mm if b_mm.dtype == dtype and b_mm.strides[-1] == dtype.itemsize else np.ascontiguousarray(b_mm, dtype)
    inside = np.asarray(inside, dtype=bool)
    if exact_edges is None:   # the edge gradients only count where the region reaches the window's edge
        exact_edges = bool(inside[0].any() or inside[-1].any() or inside[:, 0].any() or inside[:, -1].any())
    a_u, a_v = _gradients(a, exact_edges)
    b_u, b_v = _gradients(b, exact_edges)
    area = cv2.absdiff(cv2.multiply(a_u, b_v), cv2.multiply(a_v, b_u))
    area *= inside
    total = area.sum()
    if total <= 0:
        return mean_centroid_ab(a, b, inside)
    return np.array([np.vdot(area, a) / total, np.vdot(area, b) / total])


def mean_centroid_ab(a_mm: np.ndarray, b_mm: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """mean_centroid from the two wall coordinates as separate (h, w) arrays."""
    return np.array([a_mm[inside].mean(), b_mm[inside].mean()])


def footprint_centroid(ab_mm: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """Area-weighted centroid (a, b) of the pixels inside, from wall coordinates on the pixel grid."""
    return footprint_centroid_ab(ab_mm[..., 0], ab_mm[..., 1], inside)


def mean_centroid(ab_mm: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """The paper's centroid: the plain mean of the region's points."""
    return mean_centroid_ab(ab_mm[..., 0], ab_mm[..., 1], inside)
