"""Perception against analytic truth from the renderer (noise-free, 1 mm quantised z16)."""

from __future__ import annotations

import numpy as np
import pytest

from suregrip.gripper.evaluate import detect
from suregrip.perception.params import DetectParams
from suregrip.sim.truth import cone_contacts, footprint_centroid_truth
from tests.conftest import cone, fig7


@pytest.mark.parametrize("incline", [50.0, 60.0, 70.0])
def test_cone_contacts_and_slopes_match_closed_form(gripper, incline):
    rs = cone(incline)
    det = detect(rs.frame(), rs.intr, gripper, pose=rs.pose)
    assert len(det.handholds) == 1
    h = det.handholds[0]
    truth = cone_contacts(rs.scene.holds[0], gripper)
    assert h.fit.contact.all() and h.fit.observed.all()
    for k, c in enumerate(truth):
        assert abs(h.fit.u_mm[k] - c.u_mm) <= 0.5, f"finger {k + 1} u"
        assert abs(h.fit.v_mm[k] - c.v_mm) <= 0.5, f"finger {k + 1} v"
    tol = 1.0 if incline == 60.0 else 1.5
    np.testing.assert_array_less(np.abs(h.fit.slope_deg - incline), tol)


def test_sixty_degree_cone_hits_the_papers_cad_values(gripper):
    rs = cone(60.0)
    h = detect(rs.frame(), rs.intr, gripper, pose=rs.pose).handholds[0]
    np.testing.assert_array_less(np.abs(np.abs(h.fit.u_mm) - 53.9), 0.5)
    np.testing.assert_array_less(np.abs(h.fit.v_mm - 40.94), 0.5)


@pytest.mark.parametrize(("incline", "gr", "f_u", "suitable"), [(50.0, 0.0, 0, False), (70.0, 1.0, 5, True)])
def test_cone_inclination_decides_gr(gripper, incline, gr, f_u, suitable):
    rs = cone(incline)
    h = detect(rs.frame(), rs.intr, gripper, pose=rs.pose).handholds[0]
    assert (h.metrics.GR, h.metrics.f_u, h.metrics.suitable) == (gr, f_u, suitable)


def test_fig7_layout_gives_four_handholds_on_their_axes(gripper):
    rs = fig7()
    det = detect(rs.frame(), rs.intr, gripper, pose=rs.pose)
    assert len(det.handholds) == 4
    truth = np.array([footprint_centroid_truth(h) for h in rs.scene.holds])
    found = np.array([h.centroid_world_mm[:2] for h in det.handholds])
    dist = np.linalg.norm(found[:, None] - truth[None], axis=2)
    assert sorted(dist.argmin(axis=1)) == [0, 1, 2, 3]       # one handhold per hold
    assert dist.min(axis=1).max() <= 3.0


def test_plain_mean_is_pulled_towards_the_image_centre(gripper):
    """The paper's centroid over-weights the flank facing the camera; the footprint one does not."""
    rs = fig7()
    truth = np.array([footprint_centroid_truth(h) for h in rs.scene.holds])
    errs = {}
    for method in ("footprint", "mean"):
        det = detect(rs.frame(), rs.intr, gripper, DetectParams(centroid=method), pose=rs.pose)
        found = np.array([h.centroid_world_mm[:2] for h in det.handholds])
        errs[method] = np.linalg.norm(found[:, None] - truth[None], axis=2).min(axis=1)
        if method == "mean":
            centre = rs.pose.position_mm[:2]
            nearest = truth[np.linalg.norm(found[:, None] - truth[None], axis=2).argmin(axis=1)]
            # every mean centroid lies closer to the image centre than its hold's axis does
            assert np.all(np.linalg.norm(found - centre, axis=1) < np.linalg.norm(nearest - centre, axis=1))
    assert errs["mean"].mean() > 2 * errs["footprint"].mean()


@pytest.mark.parametrize("roll_deg", [0.0, 90.0, 180.0])
def test_upper_fingers_follow_the_wall_not_the_image(gripper, roll_deg):
    """A hold steeper above than below: only fingers 1-5 (upper on the wall) see the steep flank."""
    rs = cone(50.0, incline_upper_deg=75.0, base_diameter_mm=150.0, height_mm=50.0, roll_deg=roll_deg)
    h = detect(rs.frame(), rs.intr, gripper, pose=rs.pose).handholds[0]
    truth = cone_contacts(rs.scene.holds[0], gripper)
    expected = np.array([c.slope_deg for c in truth])
    assert list(expected[:5] > 70) == [True] * 5 and list(expected[5:] < 55) == [True] * 5
    np.testing.assert_array_less(np.abs(h.fit.slope_deg - expected), 2.5)
    assert list(h.metrics.qualifies) == [True] * 5 + [False] * 5
    assert (h.metrics.f_u, h.metrics.GR, h.metrics.suitable) == (5, 0.5, True)


def test_without_a_pose_the_image_up_is_taken_as_the_wall_up(gripper):
    rs = cone(50.0, incline_upper_deg=75.0, base_diameter_mm=150.0, height_mm=50.0, roll_deg=180.0)
    h = detect(rs.frame(), rs.intr, gripper).handholds[0]
    assert h.centroid_world_mm is None
    assert h.metrics.f_u == 0 and list(h.metrics.qualifies[5:]) == [True] * 5


def test_hidden_flank_contacts_never_qualify(gripper):
    """A steep cone far off-axis: the camera cannot see its far flank, so those contacts are guesses."""
    rs = cone(75.0, base_diameter_mm=110.0, height_mm=50.0, offset_mm=(190.0, 0.0))
    h = detect(rs.frame(), rs.intr, gripper, pose=rs.pose).handholds[0]
    far = np.cos(np.deg2rad(gripper.finger_angles_deg)) > 0.3      # fingers reaching away from the camera
    assert (~h.fit.observed[far]).any()
    assert not h.metrics.qualifies[~h.fit.observed].any()
    near = np.cos(np.deg2rad(gripper.finger_angles_deg)) < -0.3
    assert h.fit.observed[near].all() and h.metrics.qualifies[near].all()


def test_empty_wall_has_no_handholds(gripper):
    rs = cone(60.0)
    flat = np.full_like(rs.frame(), 450)
    assert detect(flat, rs.intr, gripper).handholds == []


def test_tilted_camera_needs_the_plane_wall(gripper):
    """Camera pitched 15° to the wall: the mode is a stripe of it, the fitted plane is the wall."""
    from suregrip.geometry import CameraPose
    from suregrip.sim.scenes import render_scene

    a = np.deg2rad(15.0)
    pitch = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    base = CameraPose.square_to_wall(0.0, -120.0, 450.0)
    pose = CameraPose(base.rotation @ pitch, base.position_mm)
    rs = render_scene(cone(60.0).scene, pose)
    det = detect(rs.frame(), rs.intr, gripper, DetectParams(wall="plane"), pose=rs.pose)
    assert len(det.handholds) == 1
    h = det.handholds[0]
    assert np.linalg.norm(h.centroid_world_mm[:2]) < 3.0
    assert abs(h.centroid_world_mm[2] - 61.0) < 1.5
    np.testing.assert_array_less(np.abs(h.fit.slope_deg[h.fit.observed] - 60.0), 3.0)
