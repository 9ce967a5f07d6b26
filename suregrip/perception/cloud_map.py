"""A point cloud as a wall map: the wall frame from a pose or a RANSAC plane, then the points binned.

A cloud (a RealSense capture through RTAB-Map, a lidar scan) has no pixel grid, so it is turned
into the one record detection runs on (DESIGN.md §2): relief above the wall plane on a regular
grid, NaN where no point fell (occlusion shadows stay unseen). Without a pose the wall is the
plane most points lie on (RANSAC), its normal turned towards the sensor at the cloud's origin,
and "up" is the cloud's +z (a map frame's), or its -y (a camera's optical frame) when +z is
nearly along the normal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from suregrip.errors import InputError
from suregrip.geometry import CameraPose
from suregrip.perception.terrain_map import TerrainMap, fuse_points
from suregrip.perception.wall import fit_wall_plane


@dataclass(frozen=True)
class CloudWall:
    """How a cloud sits on its wall: cloud_to_wall maps cloud points to wall coordinates (x right,
    y up, z relief), found from the pose given or fitted; inlier_share is the plane's support."""

    cloud_to_wall: CameraPose
    fitted: bool
    inlier_share: float


def _up_in_plane(normal: np.ndarray) -> np.ndarray:
    for up in (np.array([0.0, 0.0, 1.0]), np.array([0.0, -1.0, 0.0])):
        e_y = up - (up @ normal) * normal
        if np.linalg.norm(e_y) > 0.3:
            return e_y / np.linalg.norm(e_y)
    raise InputError("point cloud: cannot tell up on its wall plane; give --pose")


def cloud_wall(points_mm: np.ndarray, pose: CameraPose | None = None, inlier_mm: float = 4.0,
               seed: int = 0) -> CloudWall:
    """The wall of a cloud: the pose's (cloud-to-world, the wall is world z = 0) or a RANSAC plane's."""
    pts = np.asarray(points_mm, np.float64)
    if pose is not None:
        rel = pose.to_world(pts)[:, 2]
        return CloudWall(pose, False, float(np.mean(np.abs(rel) < inlier_mm)))
    plane = fit_wall_plane(pts, seed=seed, iterations=400, inlier_mm=inlier_mm)
    normal = plane.normal / np.linalg.norm(plane.normal)
    on_plane = np.abs(pts @ normal - plane.offset_mm) < inlier_mm
    centre = np.median(pts[on_plane], axis=0)
    if normal @ (np.zeros(3) - centre) < 0:        # towards the sensor at the cloud's origin
        normal = -normal
    e_y = _up_in_plane(normal)
    m = np.stack([np.cross(e_y, normal), e_y, normal])      # rows e_x, e_y, e_z (right-handed)
    origin = centre - (centre @ plane.normal - plane.offset_mm) * plane.normal     # centre's foot on the plane
    return CloudWall(CameraPose(m, -(m @ origin)), True, float(on_plane.mean()))


def point_spacing_mm(points_mm: np.ndarray, sample: int = 4000, seed: int = 0) -> float:
    """Median distance from a point to its nearest neighbour (on a sample): the cloud's resolution."""
    pts = np.asarray(points_mm, np.float64)
    rng = np.random.default_rng(seed)
    pick = pts[rng.choice(len(pts), size=min(sample, len(pts)), replace=False)]
    dist, _ = cKDTree(pts).query(pick, k=2)
    return float(np.median(dist[:, 1]))


def cloud_wall_map(points_mm: np.ndarray, wall: CloudWall, cell_mm: float | None = None) -> TerrainMap:
    """The cloud's points in wall coordinates, binned into a map of cell_mm (default: the cloud's
    point spacing, in 0.5 mm steps, at least 1 mm)."""
    w = wall.cloud_to_wall.to_world(np.asarray(points_mm, np.float64)).astype(np.float32)
    cell = cell_mm if cell_mm is not None else max(1.0, 0.5 * round(2.0 * point_spacing_mm(points_mm)))
    return fuse_points([(w[:, 0], w[:, 1], w[:, 2])], cell_mm=cell)
