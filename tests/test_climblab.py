"""The real ClimbLab terrain (BSD-3): both heightfields rendered at 0.45 m."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from suregrip.gripper.evaluate import detect
from suregrip.gripper.metrics import Thresholds
from suregrip.sim.noise import D435iNoise
from suregrip.sim.truth import hold_cells, on_holds
from tests.conftest import climblab


@pytest.mark.parametrize(("which", "at_least"), [("boulder", 20), ("testfield", 3)])
def test_handholds_found_lie_on_holds(gripper, which, at_least):
    rs = climblab(which)
    grid = rs.scene.base
    cells = hold_cells(grid, opening_mm=160.0, min_relief_mm=8.0)
    det = detect(rs.frame(D435iNoise(), 0), rs.intr, gripper, pose=rs.pose)
    assert len(det.handholds) >= at_least
    found = np.array([h.centroid_world_mm[:2] for h in det.handholds])
    on = on_holds(found, grid, cells, within_mm=10.0)
    # a region the image border cuts has the centroid of its visible part only
    w, h_img = rs.intr.width, rs.intr.height
    boxes = [cv2.boundingRect(h.contour_px) for h in det.handholds]
    clipped = np.array([x <= 1 or y <= 1 or x + bw >= w - 1 or y + bh >= h_img - 1 for x, y, bw, bh in boxes])
    print(f"\nClimbLab {which} ({det.geometry.wall} wall): {len(found)} handholds, {on.sum()} on holds, "
          f"{clipped.sum()} cut by the image border")
    assert on[~clipped].all(), [h.id for h, o, c in zip(det.handholds, on, clipped, strict=True) if not (o or c)]
    assert on.mean() >= 0.9
    # and each stands proud, in the terrain's own relief, of the wall the detector found: one depth
    # for 'mode'; for 'local' the terrain's own local wall (a grey opening, as hold_cells uses)
    true_relief = grid.relief(found[:, 0], found[:, 1])
    if det.geometry.wall == "mode":
        wall_relief = rs.pose.position_mm[2] - det.wall_depth_mm
        assert np.all(true_relief >= wall_relief + 4.0), true_relief - wall_relief
    else:
        proud = true_relief - _local_wall(grid).relief(found[:, 0], found[:, 1])
        assert np.all(proud[~clipped] >= 4.0), proud
    # each verdict is the paper's rule applied to that handhold's own fingers (docs/contracts.md §5): a finger
    # qualifies with an observed contact at least theta_s,min steep; GR >= 0.4 and f_u >= 2
    rule = Thresholds()
    for h in det.handholds:
        fit, m = h.fit, h.metrics
        assert fit.contact.shape == fit.slope_deg.shape == (gripper.finger_count,)
        assert np.isnan(fit.slope_deg[~fit.contact]).all() and np.isnan(fit.u_mm[~fit.contact]).all()
        seen = fit.slope_deg[fit.contact & fit.observed]      # NaN where too few points fit (never qualifies)
        assert (np.abs(seen[np.isfinite(seen)]) <= 90).all()
        qualifies = fit.contact & fit.observed & (np.nan_to_num(fit.slope_deg) >= rule.theta_s_min_deg)
        assert np.array_equal(m.qualifies, qualifies)
        assert m.GR == pytest.approx(qualifies.mean()) and m.f_u == int((qualifies & gripper.is_upper).sum())
        assert m.suitable == (m.GR >= rule.GR_min - 1e-9 and m.f_u >= rule.f_u_min)


def _local_wall(grid, opening_mm: float = 160.0):
    """The terrain's own wall behind its holds: a grey opening with a disc (independent of the detector)."""
    from scipy.ndimage import grey_opening

    from suregrip.sim.scene import HeightfieldGrid

    z = np.where(np.isnan(grid.z_mm), np.nanmin(grid.z_mm), grid.z_mm)
    k = max(3, int(round(opening_mm / float(np.abs(np.diff(grid.x_mm)).mean()))) | 1)
    yy, xx = np.mgrid[-(k // 2): k // 2 + 1, -(k // 2): k // 2 + 1]
    return HeightfieldGrid(grid.x_mm, grid.y_mm, grey_opening(z, footprint=(xx * xx + yy * yy) <= (k // 2) ** 2))


def test_hold_truth_is_not_everything():
    """The independent hold cells must leave gaps, or 'on a hold' would mean nothing."""
    grid = climblab("testfield").scene.base
    cells = hold_cells(grid, opening_mm=160.0, min_relief_mm=8.0)
    assert 0.1 < cells.mean() < 0.6
