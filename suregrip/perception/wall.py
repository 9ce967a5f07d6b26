"""The wall behind the holds: its depth (the paper's mode) or a fitted plane, and the wall frame."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from suregrip.errors import InputError


@dataclass(frozen=True)
class WallPlane:
    """A plane n·p = offset in camera coordinates, n the unit normal pointing towards the camera."""

    normal: np.ndarray
    offset_mm: float

    @classmethod
    def square(cls, wall_depth_mm: float) -> WallPlane:
        return cls(np.array([0.0, 0.0, -1.0]), -wall_depth_mm)

    def relief_mm(self, points_camera_mm: np.ndarray) -> np.ndarray:
        """Height of each point above the plane, towards the camera."""
        return points_camera_mm @ self.normal - self.offset_mm

    @property
    def depth_on_axis_mm(self) -> float:
        """Where the optical axis meets the wall."""
        return float(self.offset_mm / self.normal[2])


def fit_wall_plane(points_camera_mm: np.ndarray, seed: int = 0, iterations: int = 200,
                   inlier_mm: float = 3.0) -> WallPlane:
    """RANSAC then least squares on the inliers: the wall for a camera that is not square to it."""
    pts = np.asarray(points_camera_mm, dtype=np.float64).reshape(-1, 3)
    if len(pts) < 3:
        raise InputError("too few valid pixels to fit a wall plane")
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(pts), size=(iterations, 3))
    a, b, c = pts[picks[:, 0]], pts[picks[:, 1]], pts[picks[:, 2]]
    normals = np.cross(b - a, c - a)
    norms = np.linalg.norm(normals, axis=1)
    ok = norms > 1e-9
    normals, a = normals[ok] / norms[ok, None], a[ok]
    if len(normals) == 0:
        raise InputError("depth frame is degenerate: cannot fit a wall plane")
    sub = pts[rng.integers(0, len(pts), size=min(len(pts), 4000))]
    dist = np.abs(sub @ normals.T - np.sum(normals * a, axis=1))
    # The wall is the plane most points lie on or in front of; holds stand proud of it.
    score = (dist < inlier_mm).sum(axis=0)
    best = int(np.argmax(score))
    n, p0 = normals[best], a[best]
    inl = np.abs((pts - p0) @ n) < inlier_mm
    centred = pts[inl] - pts[inl].mean(axis=0)
    n = np.linalg.svd(centred, full_matrices=False)[2][-1]
    if n[2] > 0:
        n = -n
    return WallPlane(n, float(pts[inl].mean(axis=0) @ n))


@dataclass(frozen=True)
class WallFrame:
    """Orthonormal wall axes in camera coordinates: e_x right, e_y up the wall, e_z out of the wall."""

    origin: np.ndarray
    e_x: np.ndarray
    e_y: np.ndarray
    e_z: np.ndarray

    @classmethod
    def from_plane(cls, plane: WallPlane, up_camera: np.ndarray) -> WallFrame:
        e_z = plane.normal / np.linalg.norm(plane.normal)
        up = np.asarray(up_camera, dtype=float)
        e_y = up - (up @ e_z) * e_z
        if np.linalg.norm(e_y) < 1e-6:
            raise InputError(
                "camera pose: the wall's up direction is along the optical axis; cannot orient fingers"
            )
        e_y /= np.linalg.norm(e_y)
        e_x = np.cross(e_y, e_z)
        origin = np.array([0.0, 0.0, plane.depth_on_axis_mm])
        return cls(origin, e_x, e_y, e_z)

    @cached_property
    def matrix(self) -> np.ndarray:
        """Rows e_x, e_y, e_z: wall = M @ (p - origin)."""
        return np.stack([self.e_x, self.e_y, self.e_z])

    def to_wall(self, points_camera_mm: np.ndarray) -> np.ndarray:
        return (points_camera_mm - self.origin) @ self.matrix.T

    def to_camera(self, points_wall_mm: np.ndarray) -> np.ndarray:
        return np.asarray(points_wall_mm) @ self.matrix + self.origin
