"""Closed-form ground truth: where each spine tip meets a truncated cone, and the slope there."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suregrip.gripper.model import GripperModel
from suregrip.sim.scene import TruncatedCone


@dataclass(frozen=True)
class ConeContact:
    finger: int
    u_mm: float
    v_mm: float
    slope_deg: float


def _first_hit(segments: list[tuple[np.ndarray, np.ndarray, float]], gripper: GripperModel):
    """First sweep angle at which the tip circle meets one of the (start, end, slope) segments."""
    c = np.array([gripper.pivot_radius_mm, gripper.pivot_drop_mm])
    r = gripper.finger_length_mm
    best = None
    for p0, p1, slope in segments:
        d = p1 - p0
        f = p0 - c
        a, b, cc = d @ d, 2 * f @ d, f @ f - r * r
        disc = b * b - 4 * a * cc
        if disc < 0:
            continue
        for t in ((-b - np.sqrt(disc)) / (2 * a), (-b + np.sqrt(disc)) / (2 * a)):
            if 0 <= t <= 1:
                p = p0 + t * d
                phi = np.rad2deg(np.arctan2(p[1] - c[1], p[0] - c[0]))
                if gripper.open_deg <= phi <= gripper.closed_deg and (best is None or phi < best[0]):
                    best = (phi, p, slope)
    return best


def cone_contacts(cone: TruncatedCone, gripper: GripperModel) -> list[ConeContact | None]:
    """Per finger, the contact on a cone with the gripper centred on its axis (None: no contact)."""
    o = cone.height_mm + gripper.palm_clearance_mm
    far = gripper.reach_mm + 20
    out: list[ConeContact | None] = []
    for k, ang in enumerate(gripper.finger_angles_deg):
        inc = float(cone.incline_at(np.array(ang)))
        rt = cone.top_radius_mm
        rb = rt + cone.height_mm / np.tan(np.deg2rad(inc))
        top_v = o - cone.height_mm
        segs = [
            (np.array([0.0, top_v]), np.array([rt, top_v]), 0.0),
            (np.array([rt, top_v]), np.array([rb, o]), inc),
            (np.array([rb, o]), np.array([far, o]), 0.0),
        ]
        hit = _first_hit(segs, gripper)
        if hit is None:
            out.append(None)
        else:
            side = gripper.finger_side[k]
            out.append(ConeContact(k + 1, float(side * hit[1][0]), float(hit[1][1]), float(hit[2])))
    return out


def hold_cells(grid, opening_mm: float = 80.0, min_relief_mm: float = 5.0) -> np.ndarray:
    """Cells of a heightfield that stand min_relief_mm above the local wall (a grey-level opening).

    Independent of the detector: a handhold 'lies on a hold' when it sits on or next to such cells.
    """
    from scipy.ndimage import grey_opening

    z = np.where(np.isnan(grid.z_mm), np.nanmin(grid.z_mm), grid.z_mm)
    cell = float(np.abs(np.diff(grid.x_mm)).mean())
    k = max(3, int(round(opening_mm / cell)) | 1)
    yy, xx = np.mgrid[-(k // 2): k // 2 + 1, -(k // 2): k // 2 + 1]
    disc = (xx * xx + yy * yy) <= (k // 2) ** 2
    wall = grey_opening(z, footprint=disc)
    return (z - wall >= min_relief_mm) & ~np.isnan(grid.z_mm)


def on_holds(points_xy_mm: np.ndarray, grid, cells: np.ndarray, within_mm: float = 10.0) -> np.ndarray:
    """For each point, whether a hold cell of the grid lies within within_mm."""
    ys, xs = np.nonzero(cells)
    hx, hy = grid.x_mm[xs], grid.y_mm[ys]
    out = []
    for x, y in np.asarray(points_xy_mm, float).reshape(-1, 2):
        out.append(bool(np.any((hx - x) ** 2 + (hy - y) ** 2 <= within_mm**2)))
    return np.array(out, bool)


def footprint_centroid_truth(hold, margin_mm: float = 4.0, cell_mm: float = 0.2) -> np.ndarray:
    """Centroid (x, y) of where a hold stands more than margin_mm proud of the wall, by fine sampling."""
    r = hold.radius_mm + 1
    xs = np.arange(hold.x_mm - r, hold.x_mm + r, cell_mm)
    ys = np.arange(hold.y_mm - r, hold.y_mm + r, cell_mm)
    xx, yy = np.meshgrid(xs, ys)
    inside = hold.relief(xx, yy) > margin_mm
    return np.array([xx[inside].mean(), yy[inside].mean()])
