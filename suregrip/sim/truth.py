"""Ground truth the renderer knows and the detector must find: cone contacts, hold centroids, hold cells."""

from __future__ import annotations

import numpy as np

from suregrip.gripper.cone import ConeContact, cone_contacts

__all__ = ["ConeContact", "cone_contacts", "contact_view_angles_deg", "footprint_centroid_truth", "hold_cells",
           "on_holds", "relief_peaks_xy_mm"]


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


def _hidden_from(scene, p_mm: np.ndarray, eye_mm: np.ndarray, step_mm: float = 0.25) -> bool:
    """Whether the scene's surface crosses the straight line from p_mm to the camera at eye_mm
    (sampled every step_mm from 1 mm off the point until the line clears the highest relief)."""
    d = eye_mm - p_mm
    d = d / np.linalg.norm(d)
    top = scene.relief_range_mm()[1]
    if d[2] <= 0:
        return True
    t = np.arange(1.0, max((top - p_mm[2]) / d[2], 1.0) + step_mm, step_mm)
    q = p_mm + t[:, None] * d
    rel = scene.relief(q[:, 0], q[:, 1])
    return bool(np.any(rel > q[:, 2]))


def contact_view_angles_deg(cone, gripper, rendered) -> np.ndarray:
    """Per finger, the angle (deg) at which the camera of `rendered` sees the cone's flank at the
    finger's contact (gripper centred on the cone's axis): positive when the flank faces the camera
    and nothing stands between the contact and the camera, -inf when the flank faces away or a
    surface (the hold itself, another hold: an occlusion shadow) hides the contact, NaN where the
    contact is not on the flank.
    """
    out = np.full(gripper.finger_count, np.nan)
    eye = rendered.pose.position_mm
    o_mm = cone.height_mm + gripper.palm_clearance_mm
    for k, c in enumerate(cone_contacts(cone, gripper)):
        incline = float(cone.incline_at(np.array(gripper.finger_angles_deg[k])))
        if c is None or abs(c.slope_deg - incline) > 1e-6:
            continue
        lam = np.deg2rad(gripper.finger_angles_deg[k])
        r = abs(c.u_mm)
        p = np.array([cone.x_mm + r * np.cos(lam), cone.y_mm + r * np.sin(lam), o_mm - c.v_mm])
        a = np.deg2rad(incline)
        normal = np.array([np.sin(a) * np.cos(lam), np.sin(a) * np.sin(lam), np.cos(a)])
        to_cam = eye - p
        seen = float(np.degrees(np.arcsin(normal @ to_cam / np.linalg.norm(to_cam))))
        out[k] = -np.inf if seen <= 0 or _hidden_from(rendered.scene, p, eye) else seen
    return out


def relief_peaks_xy_mm(tmap, min_relief_mm: float = 20.0, spacing_mm: float = 50.0,
                       smooth_mm: float = 6.0) -> np.ndarray:
    """(n, 2) world x, y of the tops of a wall map's holds, found without the detector: maxima of the
    smoothed relief, at least min_relief_mm high, spacing_mm apart (a hold's top is a peak)."""
    from scipy import ndimage

    z = np.nan_to_num(tmap.relief_mm, nan=float(np.nanmin(tmap.relief_mm)))
    smooth = ndimage.gaussian_filter(z, smooth_mm / tmap.cell_mm)
    size = int(round(spacing_mm / tmap.cell_mm)) | 1
    peaks = (smooth == ndimage.maximum_filter(smooth, size=size)) & (smooth >= min_relief_mm)
    rows, cols = np.nonzero(peaks)
    return np.column_stack([tmap.x_mm[cols], tmap.y_mm[rows]])
