"""Oblique hand-eye views with a known pose, hidden flanks, and one frame in two encodings.

Truth is the renderer's: the cones' axes and flank inclines, the contacts in closed form
(gripper.cone) and, per contact, whether a straight line to the camera clears the scene
(sim.truth.contact_view_angles_deg). Figures are printed (run with -s).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

from suregrip.geometry import CameraPose, look_at
from suregrip.gripper.evaluate import detect
from suregrip.perception.terrain_map import (
    DepthView,
    TerrainMap,
    proud_bounds_mm,
    samples_map,
    single_view_map,
    view_samples,
)
from suregrip.sim.noise import D435iNoise
from suregrip.sim.scene import Scene, TruncatedCone
from suregrip.sim.scenes import render_scene
from suregrip.sim.truth import cone_contacts, contact_view_angles_deg
from tests.conftest import climblab, fig7

CORNERS = ((-1, 1), (1, 1), (-1, -1), (1, -1))
VIEWS = [(0, 0), (20, -15), (20, 15), (35, -15), (35, 15), (50, -15), (50, 15)]


def four_cones(inclines_deg=(55.0, 60.0, 70.0, 75.0)) -> Scene:
    """Four truncated cones (h 61 mm, base Ø135 mm) with axes ±90 / ±78 mm about the origin."""
    return Scene(tuple(TruncatedCone(sx * 90.0, sy * 78.0, 135.0, 61.0, float(a))
                       for (sx, sy), a in zip(CORNERS, inclines_deg, strict=True)), name="four-cones")


def oblique_pose(tilt_deg: float, yaw_deg: float, distance_mm: float = 450.0) -> CameraPose:
    """A camera distance_mm from the origin, tilted tilt_deg off the wall's normal looking up the wall,
    turned yaw_deg sideways."""
    t, y = np.radians(tilt_deg), np.radians(yaw_deg)
    eye = distance_mm * np.array([np.sin(y) * np.cos(t), -np.sin(t), np.cos(y) * np.cos(t)])
    return look_at(eye, (0.0, 0.0, 0.0))


@functools.cache
def rendered(tilt_deg: float, yaw_deg: float):
    return render_scene(four_cones(), oblique_pose(tilt_deg, yaw_deg))


def matches(det, scene, within_mm: float = 30.0) -> list[list[int]]:
    """Per hold, the indices of the handholds whose world centroid lies within within_mm of its axis."""
    w = np.array([h.centroid_world_mm[:2] for h in det.handholds]).reshape(-1, 2)
    return [np.flatnonzero(np.hypot(w[:, 0] - c.x_mm, w[:, 1] - c.y_mm) < within_mm).tolist() for c in scene.holds]


@pytest.mark.parametrize("tilt_deg, yaw_deg", VIEWS)
def test_oblique_views_find_each_hold_once_in_the_wall_frame(gripper, tilt_deg, yaw_deg):
    rs = rendered(tilt_deg, yaw_deg)
    scene = rs.scene
    centroid_err, slope_err = [], []
    for seed in range(2):
        det = detect(rs.frame(D435iNoise(), seed), rs.intr, gripper, pose=rs.pose)
        found = matches(det, scene)
        assert [len(f) for f in found] == [1, 1, 1, 1], f"seed {seed}: {found}"
        assert len(det.handholds) == 4, f"seed {seed}: handholds where there is no hold"
        for cone, (i,) in zip(scene.holds, found, strict=True):
            h = det.handholds[i]
            centroid_err.append(np.hypot(*(h.centroid_world_mm[:2] - (cone.x_mm, cone.y_mm))))
            truth = np.array([c.slope_deg if c else np.nan for c in cone_contacts(cone, gripper)])
            ok = h.fit.observed & np.isfinite(truth)
            slope_err.extend(np.abs(h.fit.slope_deg[ok] - truth[ok]))
            # the centroid is given back in the camera that took the frame
            np.testing.assert_allclose(rs.pose.to_world(h.centroid_camera_mm), h.centroid_world_mm, atol=1e-6)
    print(f"\ntilt {tilt_deg}° yaw {yaw_deg:+}°: centroid error {np.mean(centroid_err):.2f} mm mean, observed slope "
          f"error {np.mean(slope_err):.2f}° mean over {len(slope_err)} contacts")
    assert np.mean(centroid_err) <= 3.0
    assert len(slope_err) >= 0.4 * 2 * 4 * gripper.finger_count      # the far flanks are hidden at 50°
    assert np.mean(slope_err) <= 1.5


def test_hidden_flanks_are_unobserved_and_seen_flanks_observed(gripper):
    """Random four-cone walls, square-on at 0.33-0.38 m and oblique at 0.45 m: a contact on a flank
    the camera cannot see (facing away, or behind another hold) is unobserved and has no slope."""
    rng = np.random.default_rng(7)
    hidden, seen = [], []
    for i in range(4):
        scene = four_cones(rng.uniform(55.0, 75.0, 4))
        poses = (CameraPose.square_to_wall(0.0, 0.0, rng.uniform(330.0, 380.0)),
                 oblique_pose(rng.choice([20.0, 35.0, 50.0]), rng.choice([-15.0, 15.0])))
        for pose in poses:
            rs = render_scene(scene, pose)
            det = detect(rs.frame(D435iNoise(), i), rs.intr, gripper, pose=pose)
            for cone, found in zip(scene.holds, matches(det, scene), strict=True):
                assert len(found) == 1
                h = det.handholds[found[0]]
                angle = contact_view_angles_deg(cone, gripper, rs)
                hid, vis = h.fit.contact & np.isneginf(angle), h.fit.contact & (angle >= 10.0)
                hidden.extend(h.fit.observed[hid])
                seen.extend(h.fit.observed[vis])
                assert np.isnan(h.fit.slope_deg[h.fit.contact & ~h.fit.observed]).all()
    hidden, seen = np.array(hidden), np.array(seen)
    print(f"\nhidden-flank contacts: {hidden.size}, {100 * (1 - hidden.mean()):.1f}% unobserved; "
          f"flanks seen at >= 10°: {seen.size}, {100 * seen.mean():.1f}% observed")
    assert hidden.size >= 40 and seen.size >= 100
    assert 1 - hidden.mean() >= 0.98
    assert seen.mean() >= 0.95


def test_single_view_map_leaves_occlusion_shadows_unseen():
    """A hold hides the wall behind it from an oblique camera: in the frame's wall map those cells are
    unseen (NaN), and the cells the camera did see carry the scene's relief."""
    rs = rendered(35, 0)
    tmap = single_view_map(DepthView(rs.frame(), rs.intr, rs.pose))
    xx, yy = np.meshgrid(tmap.x_mm, tmap.y_mm)
    truth = rs.scene.relief(xx, yy)
    seen = tmap.views > 0
    assert np.nanmedian(np.abs(tmap.relief_mm[seen] - truth[seen])) < 0.5
    # just beyond the far (upper) rim of a lower cone, the wall is in its shadow
    row, col = tmap.cell_of(-90.0, -78.0 + 67.5 + 8.0)
    assert np.isnan(tmap.relief_mm[row, col])
    # on the near side the wall was seen
    row, col = tmap.cell_of(-90.0, -78.0 - 67.5 - 8.0)
    assert tmap.views[row, col] > 0 and abs(tmap.relief_mm[row, col]) < 1.0


@pytest.mark.parametrize("units", [0.001, 0.0001])
@pytest.mark.parametrize("which", ["fig7", "testfield"])
def test_uint16_and_float32_frames_of_the_same_data_agree(gripper, units, which):
    rs = fig7() if which == "fig7" else climblab("testfield")
    intr = dataclasses.replace(rs.intr, depth_units=units)
    counts = np.round(np.nan_to_num(rs.frame(D435iNoise(), 1).astype(np.float64) * rs.intr.depth_units / units))
    z16 = counts.astype(np.uint16)
    a = detect(z16, intr, gripper, pose=rs.pose)
    b = detect(z16.astype(np.float32), intr, gripper, pose=rs.pose)
    assert a.wall_depth_mm == b.wall_depth_mm
    assert a.geometry.wall == b.geometry.wall
    assert len(a.handholds) == len(b.handholds) > 0
    for ha, hb in zip(a.handholds, b.handholds, strict=True):
        np.testing.assert_allclose(ha.centroid_world_mm, hb.centroid_world_mm, atol=0.05)
        assert (ha.metrics.GR, ha.metrics.f_u, ha.metrics.suitable) == (hb.metrics.GR, hb.metrics.f_u,
                                                                       hb.metrics.suitable)
        np.testing.assert_allclose(ha.fit.slope_deg, hb.fit.slope_deg, atol=0.1)


@pytest.mark.parametrize("tilt_deg, yaw_deg", [(20, -15), (35, 15), (50, -15)])
def test_tilted_board_without_a_pose_finds_its_own_plane(gripper, tilt_deg, yaw_deg):
    """No pose: the board's plane is found by itself (RANSAC) and the frame takes the wall-map path;
    positions are checked in the camera's frame (no world is known), within 1.5x the posed targets."""
    rs = rendered(tilt_deg, yaw_deg)
    det = detect(rs.frame(D435iNoise(), 0), rs.intr, gripper)
    assert det.map is not None and len(det.handholds) == 4
    cams = np.array([h.centroid_camera_mm for h in det.handholds])
    errors, slope_err = [], []
    for cone in rs.scene.holds:
        top = rs.pose.to_camera(np.array([cone.x_mm, cone.y_mm, cone.height_mm]))
        d = np.linalg.norm(cams - top, axis=1)
        assert np.count_nonzero(d < 30.0) == 1
        h = det.handholds[int(np.argmin(d))]
        assert h.centroid_world_mm is None
        errors.append(d.min())
        truth = np.array([c.slope_deg if c else np.nan for c in cone_contacts(cone, gripper)])
        ok = h.fit.observed & np.isfinite(truth)
        slope_err.extend(np.abs(h.fit.slope_deg[ok] - truth[ok]))
    print(f"\nno pose, tilt {tilt_deg}° yaw {yaw_deg:+}°: centroid error {np.mean(errors):.2f} mm, slope error "
          f"{np.mean(slope_err):.2f}° over {len(slope_err)} contacts")
    assert np.mean(errors) <= 4.5
    assert np.mean(slope_err) <= 2.25


def test_proud_bounds_by_hand():
    """A 6 mm coarse map of a flat wall at 1 mm with a 5 x 5 cell block 10 mm proud and a cell 7 mm
    proud (not enough); a flat wall has nothing to bound."""
    relief = np.full((40, 40), 1.0, np.float32)
    relief[:, :3] = np.nan                     # unseen cells are no part of the wall's level
    relief[10:15, 20:25] = 11.0
    relief[30, 5] = 8.0
    tmap = TerrainMap(relief, np.ones((40, 40), np.uint16), np.zeros((40, 40), np.float32), (0.0, 0.0), 6.0)
    # columns 20..24 at x = 120..144 mm, rows 10..14 at y = -60..-84 mm
    assert proud_bounds_mm(tmap, 8.0, 50.0) == (70.0, 194.0, -134.0, -10.0)
    relief[10:15, 20:25] = 1.0
    assert proud_bounds_mm(tmap, 8.0, 50.0) is None


@pytest.mark.parametrize("tilt_deg, yaw_deg", [(20, -15), (50, 15)])
def test_a_views_map_of_its_holds_surround_has_the_whole_maps_cells(tilt_deg, yaw_deg):
    """The fine map of an oblique frame spans the holds (every cone's top, with the gripper's reach
    around it) and is part of the whole view's map: the same cells, the same values."""
    rs = rendered(tilt_deg, yaw_deg)
    samples = view_samples(DepthView(rs.frame(D435iNoise(), 0), rs.intr, rs.pose))
    box = proud_bounds_mm(samples_map(samples, 6.0, stride=8), 8.0, 90.0)
    for cone in rs.scene.holds:
        assert box[0] + 90.0 <= cone.x_mm <= box[1] - 90.0 and box[2] + 60.0 <= cone.y_mm <= box[3] - 60.0
    whole, part = samples_map(samples, 1.5), samples_map(samples, 1.5, box)
    assert part.relief_mm.size < 0.5 * whole.relief_mm.size
    row, col = whole.cell_of(part.origin_mm[0], part.origin_mm[1])
    rows, cols = part.shape
    inner = (slice(3, rows - 3), slice(3, cols - 3))     # the gap fill sees past a part's edge
    np.testing.assert_array_equal(part.relief_mm[inner], whole.relief_mm[row : row + rows, col : col + cols][inner])
    np.testing.assert_array_equal(part.spread_mm, whole.spread_mm[row : row + rows, col : col + cols])
    np.testing.assert_array_equal(part.views, whole.views[row : row + rows, col : col + cols])


def test_render_a_tilted_view_and_detect_it_through_the_wall_map(tmp_path):
    """`labrun render --tilt-deg --yaw-deg` writes the hand-eye view and its pose; `labrun detect` takes the
    pose from the sidecar, goes through the wall map and puts each of the four holds on its axis."""
    import json

    from tests.conftest import labrun

    view = tmp_path / "view.npy"
    r = labrun("render", "fig7", str(view), "--tilt-deg", "35", "--yaw-deg", "15")
    assert r.returncode == 0, r.stderr
    side = json.loads(view.with_name("view.npy.json").read_text())
    axis = np.asarray(side["camera_pose"]["rotation"])[:, 2]
    off_normal = np.degrees(np.arccos(np.cos(np.radians(35.0)) * np.cos(np.radians(15.0))))   # 37.7°
    assert abs(np.degrees(np.arccos(-axis[2])) - off_normal) < 0.1 and side["simulated"] is True
    r = labrun("detect", str(view))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert "wall_map" in out and out["simulated"] is True
    axes = np.array([h["axis_world_mm"] for h in side["truth"]["holds"]])
    found = np.array([h["centroid_world_mm"][:2] for h in out["handholds"]])
    error = np.linalg.norm(found[:, None] - axes[None], axis=2)
    assert len(found) == 4 and (np.sort(error.argmin(axis=1)) == np.arange(4)).all()
    assert error.min(axis=0).max() < 5.0
    r = labrun("render", "fig7", str(tmp_path / "x.npy"), "--tilt-deg", "90")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--tilt-deg" in r.stderr
