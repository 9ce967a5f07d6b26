"""Where a handhold is: the centroid of its footprint on the wall.

Every pixel of the region is weighted by the wall area its surface patch covers, the Jacobian of
pixel -> wall coordinates. The paper's plain mean of points over-weights the flank facing the camera
(it fills more pixels), which pulls an off-axis hold towards the image centre; it stays as 'mean'.
"""

from __future__ import annotations

import numpy as np


def footprint_centroid(ab_mm: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """Area-weighted centroid (a, b) of the pixels inside, from wall coordinates on the pixel grid."""
    a, b = ab_mm[..., 0], ab_mm[..., 1]
    a_v, a_u = np.gradient(a)
    b_v, b_u = np.gradient(b)
    area = np.abs(a_u * b_v - a_v * b_u) * inside
    total = area.sum()
    if total <= 0:
        return mean_centroid(ab_mm, inside)
    return np.array([(area * a).sum() / total, (area * b).sum() / total])


def mean_centroid(ab_mm: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """The paper's centroid: the plain mean of the region's points."""
    return ab_mm[inside][:, :2].mean(axis=0)
