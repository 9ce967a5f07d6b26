"""Accuracy with D435i errors (noise, 1 mm units, stereo shadows, speckle) over many seeds.

The paper reports ±6° slope error and ±7.77 mm position error; we aim to halve them. The measured
figures are printed (run with -s) and quoted in README.
"""

from __future__ import annotations

import numpy as np

from suregrip.gripper.evaluate import detect
from suregrip.sim.noise import D435iNoise
from suregrip.sim.truth import cone_contacts, footprint_centroid_truth
from tests.conftest import cone, fig7

SEEDS = range(20)


def test_slope_error_over_seeds(gripper):
    errors = []
    for offset in ((0.0, 0.0), (90.0, -77.5)):
        rs = cone(60.0, offset_mm=offset)
        truth = np.array([c.slope_deg for c in cone_contacts(rs.scene.holds[0], gripper)])
        for seed in SEEDS:
            h = detect(rs.frame(D435iNoise(), seed), rs.intr, gripper, pose=rs.pose).handholds[0]
            ok = h.fit.observed
            errors.extend(np.abs(h.fit.slope_deg[ok] - truth[ok]))
    errors = np.asarray(errors)
    print(f"\nslope error, 60° cone, {len(SEEDS)} seeds x 2 positions: mean {errors.mean():.2f}°, "
          f"p95 {np.percentile(errors, 95):.2f}°, max {errors.max():.2f}° over {len(errors)} contacts")
    assert len(errors) >= 0.9 * 2 * len(SEEDS) * gripper.finger_count
    assert errors.mean() <= 3.0


def test_centroid_error_over_seeds(gripper):
    rs = fig7()
    truth = np.array([footprint_centroid_truth(h) for h in rs.scene.holds])
    errors = []
    for seed in SEEDS:
        det = detect(rs.frame(D435iNoise(), seed), rs.intr, gripper, pose=rs.pose)
        assert len(det.handholds) == 4, f"seed {seed}"
        found = np.array([h.centroid_world_mm[:2] for h in det.handholds])
        errors.extend(np.linalg.norm(found[:, None] - truth[None], axis=2).min(axis=1))
    errors = np.asarray(errors)
    print(f"\ncentroid error, four-hold wall, {len(SEEDS)} seeds: mean {errors.mean():.2f} mm, "
          f"max {errors.max():.2f} mm")
    assert errors.mean() <= 4.0
