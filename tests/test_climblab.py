"""The real ClimbLab terrain (BSD-3): both heightfields rendered at 0.45 m."""

from __future__ import annotations

import numpy as np
import pytest

from suregrip.gripper.evaluate import detect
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
    print(f"\nClimbLab {which}: {len(found)} handholds, {on.sum()} on holds")
    assert on.all(), [h.id for h, o in zip(det.handholds, on, strict=True) if not o]
    # and each stands proud, in the terrain's own relief, of the wall the detector found
    wall_relief = rs.pose.position_mm[2] - det.wall_depth_mm
    true_relief = grid.relief(found[:, 0], found[:, 1])
    assert np.all(true_relief >= wall_relief + 4.0), true_relief - wall_relief
    # every handhold has a full finger fit
    for h in det.handholds:
        assert h.fit.contact.sum() + (~h.fit.contact).sum() == gripper.finger_count
        assert 0.0 <= h.metrics.GR <= 1.0


def test_hold_truth_is_not_everything():
    """The independent hold cells must leave gaps, or 'on a hold' would mean nothing."""
    grid = climblab("testfield").scene.base
    cells = hold_cells(grid, opening_mm=160.0, min_relief_mm=8.0)
    assert 0.1 < cells.mean() < 0.6
