"""Natural terrain, part 2: the ClimbLab test field seen obliquely by a hand-eye camera (issue #16).

Views rendered 0.45 m from the field's centre, square-on and tilted 20°, 35° and 50° (the camera
below the target, looking up the wall) at ±15° of yaw, with D435i noise, seeds 0 and 1: 14 frames.
An oblique frame with its pose goes through a wall map (evaluate.detect_posed_frame). Each must find
Tohoku's graspable points as the square-on test does (test_terrain_dense.score and in_view: recall
over the points in view, precision over the holds found, 30 mm in the wall plane).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from suregrip.geometry import look_at
from suregrip.gripper.evaluate import detect
from suregrip.sim.climblab import TEST_FIELD, load_graspable_points, load_heightfield
from suregrip.sim.noise import D435iNoise
from suregrip.sim.scene import Scene
from suregrip.sim.scenes import render_scene
from tests.test_terrain_dense import score

DISTANCE_MM = 450.0
VIEWS_DEG = [(0.0, 0.0)] + [(tilt, yaw) for tilt in (20.0, 35.0, 50.0) for yaw in (-15.0, 15.0)]


@functools.cache
def _oblique_view(tilt_deg: float, yaw_deg: float):
    """The test field rendered from DISTANCE_MM, tilted (camera below) and yawed about its centre."""
    grid = load_heightfield(TEST_FIELD)
    x0, x1, y0, y1 = grid.extent_mm
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
    t, y = np.radians(tilt_deg), np.radians(yaw_deg)
    eye = centre + DISTANCE_MM * np.array([np.sin(y) * np.cos(t), -np.sin(t), np.cos(y) * np.cos(t)])
    return render_scene(Scene(base=grid, name="testfield"), look_at(eye, centre))


def _cases():
    """(tilt, yaw, seed) of every frame."""
    for tilt, yaw in VIEWS_DEG:
        for seed in (0, 1):
            yield pytest.param(tilt, yaw, seed, id=f"tilt{tilt:.0f}-yaw{yaw:+.0f}-seed{seed}")


@pytest.mark.parametrize(("tilt_deg", "yaw_deg", "seed"), list(_cases()))
def test_oblique_views_match_tohoku_points(gripper, tilt_deg, yaw_deg, seed):
    rs = _oblique_view(tilt_deg, yaw_deg)
    det = detect(rs.frame(D435iNoise(), seed), rs.intr, gripper, pose=rs.pose)
    assert (det.map is not None) == (tilt_deg > 0)       # oblique: the wall map path
    s = score(rs, det, load_graspable_points())
    print(f"\ntest field tilted {tilt_deg:.0f}°, yaw {yaw_deg:+.0f}°, seed {seed}: {s['in_view']} Tohoku "
          f"points in view, {s['found']} handholds, recall {s['recall']:.1%}, precision {s['precision']:.1%}")
    assert s["recall"] >= 0.90
    assert s["precision"] >= 0.80
