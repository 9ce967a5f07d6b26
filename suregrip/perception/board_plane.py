"""A tilted flat board without a pose: the wall found by itself, as a pose of the camera to that wall.

When the paper's mode finds no flat board square to the camera, the frame may still be a flat board
seen obliquely: then most measured points lie on one plane (RANSAC), tilted off the optical axis.
Its wall frame (x right, y up as the image's up projected onto the wall, z out of it) is returned as
a camera-to-wall pose, so the frame takes the same wall-map path as a frame with a known pose.
"""

from __future__ import annotations

import math

import numpy as np

from suregrip.geometry import CameraPose, Intrinsics, deproject
from suregrip.perception.wall import WallFrame, fit_wall_plane


def tilted_board_pose(z_mm: np.ndarray, valid: np.ndarray, intr: Intrinsics, min_inlier_share: float = 0.5,
                      min_tilt_deg: float = 2.0, inlier_mm: float = 3.0, stride: int = 4) -> CameraPose | None:
    """The camera-to-wall pose of a flat board seen obliquely, or None when the frame is no such board
    (fewer than min_inlier_share of the measured points within inlier_mm of the best plane, or a
    plane less than min_tilt_deg off square)."""
    vv, uu = np.mgrid[0 : intr.height : stride, 0 : intr.width : stride]
    ok = valid[::stride, ::stride]
    if np.count_nonzero(ok) < 50:
        return None
    pts = deproject(uu[ok], vv[ok], z_mm[::stride, ::stride][ok], intr)
    plane = fit_wall_plane(pts, inlier_mm=inlier_mm)
    share = float(np.mean(np.abs(plane.relief_mm(pts)) < inlier_mm))
    tilt = math.degrees(math.acos(min(1.0, abs(float(plane.normal[2])))))
    if share < min_inlier_share or tilt <= min_tilt_deg:
        return None
    frame = WallFrame.from_plane(plane, np.array([0.0, -1.0, 0.0]))
    m = frame.matrix                       # wall = M (camera - origin): M is the camera-to-wall rotation
    return CameraPose(m, -(m @ frame.origin))
