"""Natural terrain, part 1: a local wall behind each hold, and touching holds split (wall='local').

The ClimbLab test field (folded, tilted, holds touching) rendered as D435i frames at 0.45 m and
0.8 m, scored against Tohoku's 94 off-board graspable points (a peer's output, not ground truth).
A Tohoku point counts as "in view" when it projects inside the image and the clean render has a
depth at that pixel within the D435i's working range (D435iNoise's min_z_mm .. max_z_mm: the
camera measures the field there; nearer than Min-Z it returns no depth); for a frame that goes
through a wall map (an oblique pose) the point must also lie inside the box the map spans (the wall
seen within 1.6 times the median measured range, terrain_map.view_samples, docs/contracts.md §4.2).
Only those count for recall. Precision asks, of every handhold found, whether one of the 94 lies
within 30 mm of it in the wall plane.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from suregrip.geometry import CameraPose, project
from suregrip.gripper.evaluate import detect
from suregrip.perception.handholds import uses_wall_map
from suregrip.perception.params import DetectParams
from suregrip.perception.terrain_map import DepthView, view_samples
from suregrip.sim.climblab import load_graspable_points
from suregrip.sim.noise import D435iNoise
from suregrip.sim.scene import Scene, TruncatedCone
from suregrip.sim.scenes import render_scene
from tests.conftest import climblab, cone, fig7

WITHIN_MM = 30.0


def in_view(rs, points_mm: np.ndarray, noise: D435iNoise | None = None) -> np.ndarray:
    """Tohoku points the camera sees: inside the image, the render has a depth there that the sensor
    measures (within its working range), and, on the map path, inside the box the map spans."""
    noise = noise or D435iNoise()
    cam = rs.pose.to_camera(points_mm)
    px = project(cam, rs.intr)
    u, v = np.rint(px[:, 0]).astype(int), np.rint(px[:, 1]).astype(int)
    inside = (u >= 0) & (u < rs.intr.width) & (v >= 0) & (v < rs.intr.height)
    z = rs.z_mm
    with np.errstate(invalid="ignore"):
        measured = np.isfinite(z) & (z >= noise.min_z_mm) & (z <= noise.max_z_mm)
    seen = np.zeros(len(points_mm), bool)
    seen[inside] = measured[v[inside], u[inside]]
    if uses_wall_map(DetectParams(), rs.pose):      # the box the map spans (view_samples' range cut)
        depth = np.where(measured, z / rs.intr.depth_scale_mm, 0.0).astype(np.float32)
        x0, x1, y0, y1 = view_samples(DepthView(depth, rs.intr, rs.pose)).bounds_mm
        seen &= (points_mm[:, 0] >= x0) & (points_mm[:, 0] <= x1) & (points_mm[:, 1] >= y0) & (points_mm[:, 1] <= y1)
    return seen


def score(rs, det, points_mm: np.ndarray) -> dict:
    view = in_view(rs, points_mm)
    found = np.array([h.centroid_world_mm[:2] for h in det.handholds]).reshape(-1, 2)
    dist = np.linalg.norm(points_mm[:, None, :2] - found[None], axis=2)
    recall = float((dist[view].min(axis=1) <= WITHIN_MM).mean()) if len(found) else 0.0
    precision = float((dist.min(axis=0) <= WITHIN_MM).mean()) if len(found) else 0.0
    return {"in_view": int(view.sum()), "found": len(found), "recall": recall, "precision": precision}


@pytest.mark.parametrize("distance_mm", [450.0, 800.0])
def test_test_field_matches_tohoku_points(gripper, distance_mm):
    rs = climblab("testfield", distance_mm)
    points = load_graspable_points()
    assert points.shape == (94, 3)
    for seed in (0, 1):
        det = detect(rs.frame(D435iNoise(), seed), rs.intr, gripper, pose=rs.pose)
        assert det.geometry.wall == "local"          # 'auto' sees no flat board here
        s = score(rs, det, points)
        print(f"\ntest field at {distance_mm / 1000:.2f} m, seed {seed}: {s['in_view']} of 94 Tohoku points in "
              f"view, {s['found']} handholds, recall {s['recall']:.1%}, precision {s['precision']:.1%}")
        assert s["recall"] >= 0.90
        assert s["precision"] >= 0.80


def test_paper_mask_fails_on_the_test_field(gripper):
    """The reason for all this: one wall depth finds a handful of merged regions."""
    rs = climblab("testfield")
    det = detect(rs.frame(D435iNoise(), 0), rs.intr, gripper, DetectParams(wall="mode"), pose=rs.pose)
    s = score(rs, det, load_graspable_points())
    assert s["found"] <= 10 and s["recall"] < 0.5


def test_auto_keeps_the_papers_mode_on_flat_boards(gripper):
    for rs in (fig7(), cone(60.0), cone(70.0)):
        det = detect(rs.frame(D435iNoise(), 0), rs.intr, gripper, pose=rs.pose)
        assert det.geometry.wall == "mode"


def test_local_relief_on_a_tilted_wall(gripper):
    """A cone on a wall tilted ~12° across the image: relief and the fit are above the wall behind it."""
    rs = cone(60.0)
    flat = rs.frame()
    u = np.arange(rs.intr.width, dtype=np.float64)
    tilted = np.where(flat > 0, np.rint(flat + (u[None, :] - rs.intr.ppx) * 0.25), 0).astype(np.uint16)
    ref = detect(flat, rs.intr, gripper, pose=rs.pose).handholds[0]
    det = detect(tilted, rs.intr, gripper, pose=rs.pose)
    assert det.geometry.wall == "local"
    assert len(det.handholds) == 1
    h = det.handholds[0]
    # the cone is 61 mm tall above its own wall; min_height and the fit see that, not the tilt
    assert abs(h.fit.top_relief_mm - rs.scene.holds[0].height_mm) <= 3.0
    assert abs(h.fit.top_relief_mm - ref.fit.top_relief_mm) <= 3.0
    assert h.fit.contact.all()
    # the fit is in the camera-square frame (the tilt shears the cone), so only a loose slope check
    assert np.nanmax(np.abs(h.fit.slope_deg - ref.fit.slope_deg)) <= 15.0
    assert np.linalg.norm(h.centroid_world_mm[:2] - ref.centroid_world_mm[:2]) <= 4.0
    # the paper's single wall depth cannot cope: the mode is one stripe of the tilted wall
    mode = detect(tilted, rs.intr, gripper, DetectParams(wall="mode"), pose=rs.pose)
    assert len(mode.handholds) != 1 or abs(mode.handholds[0].fit.top_relief_mm - 61.0) > 3.0


@functools.cache
def _touching_pair():
    holds = (TruncatedCone(-60.0, 0.0, 135.0, 50.0, 60.0), TruncatedCone(60.0, 0.0, 135.0, 50.0, 60.0))
    return render_scene(Scene(holds, name="pair"), CameraPose.square_to_wall(0.0, 0.0, 450.0))


def test_touching_holds_are_split(gripper):
    """Two cones whose bases overlap: one region for the paper's mask, two handholds split."""
    rs = _touching_pair()
    frame = rs.frame(D435iNoise(), 0)
    merged = detect(frame, rs.intr, gripper, DetectParams(wall="mode"), pose=rs.pose)
    assert len(merged.handholds) == 1
    det = detect(frame, rs.intr, gripper, DetectParams(wall="local"), pose=rs.pose)
    assert len(det.handholds) == 2
    xs = sorted(h.centroid_world_mm[0] for h in det.handholds)
    np.testing.assert_allclose(xs, [-60.0, 60.0], atol=6.0)
    for h in det.handholds:
        assert abs(h.centroid_world_mm[1]) <= 3.0
        assert abs(h.fit.top_relief_mm - 50.0) <= 3.0


def test_split_can_be_switched_off(gripper):
    rs = _touching_pair()
    det = detect(rs.frame(D435iNoise(), 0), rs.intr, gripper, DetectParams(wall="local", split_dynamic_mm=0),
                 pose=rs.pose)
    assert len(det.handholds) == 1


def test_detect_params_reject_nonsense():
    from suregrip.errors import InputError

    for bad in ({"wall": "bogus"}, {"local_window_mm": 0}, {"flat_share": 1.5}, {"split_dynamic_mm": -1}):
        with pytest.raises(InputError):
            DetectParams(**bad)
