"""Ground truth the renderer knows and the detector must find: cone contacts, hold centroids, hold cells."""

from __future__ import annotations

import numpy as np

from suregrip.gripper.cone import ConeContact, cone_contacts

__all__ = ["ConeContact", "cone_contacts", "footprint_centroid_truth", "hold_cells", "on_holds"]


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
