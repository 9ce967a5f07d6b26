"""Point clouds: the two real RealSense captures of ClimbLab bouldering boards, and clouds made from
the renderer's truth. The holds' tops are found without the detector (sim.truth.relief_peaks_xy_mm)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from suregrip.devices.cloud_files import load_cloud_mm
from suregrip.geometry import CameraPose
from suregrip.gripper.evaluate import detect_cloud
from suregrip.perception.world_points import world_points
from suregrip.sim.climblab import DATA_DIR
from suregrip.sim.noise import D435iNoise
from suregrip.sim.scenes import fig7_scene
from suregrip.sim.truth import relief_peaks_xy_mm
from tests.conftest import labrun
from tests.test_perception_oblique import four_cones, matches

BOARDS = {"vertical": DATA_DIR / "vertical_bouldering_holds.pcd", "leaning": DATA_DIR / "leaning_bouldering_holds.pcd"}


@pytest.mark.parametrize("board", ["vertical", "leaning"])
def test_real_boards_give_each_hold_once(gripper, board):
    det = detect_cloud(load_cloud_mm(BOARDS[board]), gripper)
    assert det.wall.fitted and det.wall.inlier_share > 0.4
    tops = relief_peaks_xy_mm(det.map)
    assert len(tops) == 10            # both boards carry ten holds whose tops the camera saw
    found = np.array([h.centroid_world_mm[:2] for h in det.handholds])
    near = np.linalg.norm(tops[:, None] - found[None], axis=2) < 35.0
    print(f"\n{board} board: {len(found)} handholds, {near.any(axis=1).sum()} of {len(tops)} hold tops matched")
    assert (near.sum(axis=1) == 1).all(), "a hold found twice or not at all"
    assert (near.sum(axis=0) == 1).all(), "a handhold on bare board"


def _cloud_of(scene, step_mm: float = 2.0, tilt_deg: float = 25.0) -> tuple[np.ndarray, CameraPose]:
    """The scene's surface sampled every step_mm, in the frame of a sensor 450 mm from the wall and
    tilted tilt_deg: (points in that frame, its sensor-to-world pose)."""
    xs = np.arange(-250.0, 250.0, step_mm)
    xx, yy = np.meshgrid(xs, xs)
    world = np.column_stack([xx.ravel(), yy.ravel(), scene.relief(xx, yy).ravel()])
    t = np.radians(tilt_deg)
    rot_x = np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])
    pose = CameraPose(rot_x, np.array([0.0, -100.0, 450.0]))
    return pose.to_camera(world), pose


def test_synthetic_cloud_with_and_without_pose(gripper):
    scene = four_cones()
    cloud, pose = _cloud_of(scene)
    with_pose = detect_cloud(cloud, gripper, pose=pose)
    assert [len(f) for f in matches(with_pose, scene, 3.0)] == [1, 1, 1, 1]
    fitted = detect_cloud(cloud, gripper)          # the plane found by itself: the same holds, same places
    assert fitted.wall.fitted
    a = np.array([h.centroid_camera_mm for h in with_pose.handholds])
    b = np.array([h.centroid_camera_mm for h in fitted.handholds])
    assert len(a) == len(b) == 4
    assert np.linalg.norm(a[:, None] - b[None], axis=2).min(axis=1).max() < 3.0


def test_a_camera_cloud_centres_a_rock_on_its_footprint(gripper):
    """The cloud one D435i frame of the paper's four holds gives (their far flanks unseen): the cone
    and the cap are centred on their seen outline's circle, the rock (not round) on its footprint."""
    rs = fig7_scene()
    pts = world_points(rs.frame(D435iNoise(), 0), rs.intr, rs.pose)
    world = np.column_stack([pts.x_mm, pts.y_mm, pts.z_mm]).astype(np.float64)
    det = detect_cloud(rs.pose.to_camera(world), gripper, pose=rs.pose)
    axes = np.array([h["axis_world_mm"] for h in rs.truth["holds"]])
    found = np.array([h.centroid_world_mm[:2] for h in det.handholds])
    error = np.linalg.norm(found[:, None] - axes[None], axis=2)
    print(f"\nfig7 camera cloud: centroid errors {np.round(error.min(axis=0), 1)} mm")
    assert len(found) == 4 and (np.sort(error.argmin(axis=1)) == np.arange(4)).all()
    assert error.min(axis=0).max() < 6.0


def test_cli_detects_a_ply_cloud_and_draws_it(tmp_path):
    from plyfile import PlyData, PlyElement

    cloud, pose = _cloud_of(four_cones(), step_mm=2.5)
    vertex = np.array([tuple(p) for p in cloud / 1000.0], dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    ply = tmp_path / "wall.ply"
    PlyData([PlyElement.describe(vertex, "vertex")]).write(str(ply))
    pose_file = tmp_path / "pose.json"
    pose_file.write_text(json.dumps(pose.to_dict()))
    png, stages = tmp_path / "overlay.png", tmp_path / "stages"
    r = labrun("detect", str(ply), "--pose", str(pose_file), "--overlay", str(png), "--debug-dir", str(stages))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["wall_fit"]["source"] == "pose" and out["wall_map"]["cell_mm"] == 2.5
    axes = np.array([[c.x_mm, c.y_mm] for c in four_cones().holds])
    found = np.array([h["centroid_world_mm"][:2] for h in out["handholds"]])
    assert len(found) == 4 and np.linalg.norm(found[:, None] - axes[None], axis=2).min(axis=0).max() < 3.0
    import cv2

    picture = cv2.imread(str(png))
    assert picture is not None and picture.shape[0] >= 200
    assert {"0_input.png", "4_overlay.png"} <= {p.name for p in stages.iterdir()}


def test_cli_cloud_errors_are_one_line(tmp_path):
    bad = tmp_path / "bad.pcd"
    bad.write_text("not a pcd\n")
    r = labrun("detect", str(bad))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "bad.pcd" in r.stderr
    r = labrun("detect", str(BOARDS["vertical"]), "--frame", "2")
    assert r.returncode == 2 and "point cloud" in r.stderr and "Traceback" not in r.stderr


def test_cli_cloud_input_that_is_no_wall_is_said_so(tmp_path):
    """A cloud on a line is refused naming the cloud (not 'depth frame is degenerate'); --wall pose without
    --pose is refused (a cloud's wall is then a RANSAC plane, not a pose); a cube of random points, which
    gives hundreds of 'handholds', comes with a warning that the cloud may not be a wall."""
    from plyfile import PlyData, PlyElement

    def ply(name, pts):
        vertex = np.array([tuple(p) for p in pts], dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
        PlyData([PlyElement.describe(vertex, "vertex")]).write(str(tmp_path / name))
        return str(tmp_path / name)

    line = ply("line.ply", np.column_stack([np.linspace(0.0, 1.0, 500)] * 3))
    r = labrun("detect", line)
    assert r.returncode == 2 and "Traceback" not in r.stderr and r.stdout == ""
    assert r.stderr.strip().splitlines() == [f"labrun: error: {line}: its points lie on a line (or one point): "
                                             "there is no wall plane to fit; give a cloud of a wall"]
    r = labrun("detect", str(BOARDS["vertical"]), "--wall", "pose")
    assert r.returncode == 2 and r.stdout == "" and len(r.stderr.strip().splitlines()) == 1
    assert "--wall pose needs the cloud-to-world pose (--pose POSE.json)" in r.stderr
    cube = ply("cube.ply", np.random.default_rng(0).random((20000, 3)))
    r = labrun("detect", cube)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["wall_fit"]["inlier_share"] < 0.2
    assert "this cloud may not be a wall" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = labrun("detect", str(BOARDS["vertical"]))
    assert r.returncode == 0 and r.stderr == ""
