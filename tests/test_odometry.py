"""RGB-D visual odometry against synthetic sequences with exact poses, and through a real .db3 round trip."""

from __future__ import annotations

import functools

import cv2
import numpy as np
import pytest

from suregrip.errors import InputError
from suregrip.geometry import CameraPose, Intrinsics
from suregrip.gripstate.odometry import RGBDOdometry, trajectory_error_mm
from suregrip.sim.surface_renderer import SurfaceRenderer, wall_footprint_mm
from suregrip.sim.texture import WallTexture
from suregrip.sim.vo_sequence import VO_NOISE, holds_scene, make_vo_sequence

SMALL = Intrinsics(320, 240, 192.1, 192.1, 159.75, 118.2)


@functools.cache
def full_res(noisy: bool = False):
    """The real 640x480 frames of the 5 s / 20 mm move, at 6 fps (30 frames) to keep the test short."""
    extra = dict(depth_noise=VO_NOISE, image_noise_sigma=2.0, seed=5) if noisy else {}
    return make_vo_sequence("holds", fps=6, **extra)


def run(seq, frames=None):
    vo = RGBDOdometry(seq.intr, initial_pose=seq.poses[0])
    frames = frames if frames is not None else zip(seq.bgr, seq.depth, strict=True)
    return vo, [vo.track(c, d) for c, d in frames]


def positions(results):
    return np.array([r.position_mm for r in results])


def test_renderer_matches_the_exact_ray_caster():
    from suregrip.sim.render import render_depth_mm

    scene, centre = holds_scene()
    pose = CameraPose.square_to_wall(*centre, 300.0)
    r = SurfaceRenderer(scene, wall_footprint_mm(SMALL, [pose], -1.0, 10.0), intr=SMALL)
    z, bgr = r.render(pose)
    ref = render_depth_mm(scene, SMALL, pose)
    both = np.isfinite(z) & np.isfinite(ref)
    assert both.mean() > 0.99
    assert np.mean(np.abs(z[both] - ref[both]) < 0.05) > 0.995  # all but silhouette pixels (0.3 %)
    warm, _ = r.render(CameraPose.square_to_wall(centre[0] + 0.2, centre[1], 300.0), z)
    cold, _ = r.render(CameraPose.square_to_wall(centre[0] + 0.2, centre[1], 300.0))
    ok = np.isfinite(warm) & np.isfinite(cold)
    assert np.mean(np.abs(warm[ok] - cold[ok]) < 0.01) > 0.999


def test_full_resolution_clean_move_is_within_a_tenth_of_a_millimetre():
    # measured 0.025 mm RMS / 0.05 mm max at 30 fps (bench_vo.py); 0.1 mm leaves 4x margin, 5x under the goal
    seq = full_res()
    assert seq.bgr.shape[1:] == (480, 640, 3) and len(seq) == 30
    vo, res = run(seq)
    assert all(r.ok for r in res)
    err = trajectory_error_mm(positions(res), seq.positions_mm)
    assert err["rms_mm"] <= 0.1 and err["max_mm"] <= 0.2
    final = res[-1]
    assert np.linalg.norm(final.position_mm - res[0].position_mm) == pytest.approx(20.0, abs=0.2)
    assert np.allclose(final.rotation, seq.poses[-1].rotation, atol=1e-3)
    assert final.matrix.shape == (4, 4) and final.n_inliers >= 100


def test_noisy_move_meets_the_half_millimetre_goal():
    # D435i depth noise (0.4 mm RMS at 300 mm) and image noise: measured 0.026 mm RMS / 0.049 mm max
    seq = full_res(noisy=True)
    _, res = run(seq)
    err = trajectory_error_mm(positions(res), seq.positions_mm)
    assert err["rms_mm"] <= 0.1 and err["max_mm"] <= 0.25


def test_variance_grows_with_blur_and_a_blank_frame_fails():
    seq = full_res()
    _, sharp = run(seq)
    blurred = [(cv2.GaussianBlur(c, (0, 0), 2.5) if i else c, d) for i, (c, d) in enumerate(zip(seq.bgr, seq.depth,
                                                                                             strict=True))]
    _, soft = run(seq, blurred)
    v_sharp = np.median([r.var_mm2 for r in sharp[1:]])
    v_soft = np.median([r.var_mm2 for r in soft[1:]])
    assert v_soft > 2 * v_sharp  # measured 3.3e-4 -> 2.5e-3 mm² (fewer corners, larger residuals)
    frames = list(zip(seq.bgr, seq.depth, strict=True))
    frames[5] = (np.full_like(seq.bgr[5], 128), seq.depth[5])
    vo, res = run(seq, frames)
    assert not res[5].ok and res[5].var_mm2 >= 1e5 and res[5].n_inliers == 0
    assert np.allclose(res[5].position_mm, res[4].position_mm)  # holds the last good pose
    assert res[6].ok  # and picks the track up again
    assert np.linalg.norm(res[6].position_mm - seq.positions_mm[6]) < 0.2


def test_blank_texture_gives_no_track():
    seq = make_vo_sequence("holds", intr=SMALL, texture=WallTexture(blank=True), duration_s=0.4, fps=5)
    _, res = run(seq)
    assert not any(r.ok for r in res)
    assert all(r.var_mm2 >= 1e5 for r in res)


def test_keyframes_bound_drift_on_a_long_move():
    seq = make_vo_sequence("holds", intr=SMALL, move_mm=120.0, duration_s=6.0, fps=10, rotation_deg=3.0)
    vo, res = run(seq)
    assert vo.keyframes >= 2  # the image moved ~80 px: the first keyframe had to be replaced
    assert all(r.ok for r in res)
    err = trajectory_error_mm(positions(res), seq.positions_mm)
    assert err["max_mm"] <= 1.0  # measured 0.26 mm RMS, 0.52 mm max over 120 mm at 320x240
    assert res[-1].var_mm2 > res[1].var_mm2  # the keyframe's own uncertainty is carried on


def test_recording_round_trip_gives_the_same_poses(tmp_path):
    pytest.importorskip("pyrealsense2")
    from suregrip.devices.rgbd_recording import read_rgbd_recording
    from suregrip.sim.rgbd_recording import write_rgbd_recording

    seq = make_vo_sequence("holds", fps=2)  # 10 frames at 640x480
    path = write_rgbd_recording(tmp_path / "vo.db3", seq.bgr, seq.depth, seq.intr, seq.fps)
    rec = read_rgbd_recording(path, align=False)
    assert len(rec) == len(seq) and rec.intrinsics == seq.intr
    assert np.array_equal(rec.depth, seq.depth) and np.array_equal(rec.bgr, seq.bgr)
    assert np.allclose(rec.t_s, seq.t_s)
    _, mem = run(seq)
    _, played = run(seq, zip(rec.bgr, rec.depth, strict=True))
    assert np.array_equal(positions(mem), positions(played))
    aligned = read_rgbd_recording(path)  # rs.align moves a few percent of colour pixels by one pixel
    assert np.array_equal(aligned.depth, seq.depth)
    assert np.mean(np.all(aligned.bgr == seq.bgr, axis=-1)) > 0.9
    _, al = run(seq, zip(aligned.bgr, aligned.depth, strict=True))
    assert np.abs(positions(al) - positions(mem)).max() < 0.2


def test_rgbd_recording_with_frames_playback_cannot_deliver_is_refused(tmp_path):
    """Never a shorter sequence in silence: the reader names the depth frames that did not come out."""
    pytest.importorskip("pyrealsense2")
    from suregrip.devices.rgbd_recording import read_rgbd_recording
    from suregrip.sim.rgbd_recording import write_rgbd_recording
    from tests.test_realsense_recording import cut_depth_frames

    seq = make_vo_sequence("holds", fps=2)
    path = write_rgbd_recording(tmp_path / "vo.db3", seq.bgr, seq.depth, seq.intr, seq.fps)
    cut_depth_frames(path, {0, 7})
    with pytest.raises(InputError) as err:
        read_rgbd_recording(path, align=False)
    message = str(err.value)
    assert str(path) in message and f"of the {len(seq)} depth frames" in message
    assert "missing frame numbers: 0, 7." in message


def test_recording_without_colour_is_refused(tmp_path):
    pytest.importorskip("pyrealsense2")
    from suregrip.devices.rgbd_recording import read_rgbd_recording
    from suregrip.sim.recording import write_recording

    path = write_recording(tmp_path / "depth.db3", [np.full((240, 320), 300, np.uint16)] * 2, SMALL)
    with pytest.raises(InputError, match="needs depth and color"):
        read_rgbd_recording(path)


@pytest.mark.parametrize("image, depth, match", [
    (np.zeros((240, 320, 3), np.uint8), np.zeros((480, 640), np.uint16), "must both be"),
    (np.zeros((480, 640, 3), np.uint8), np.zeros((240, 320), np.uint16), "must both be"),
    (np.zeros((240, 320, 3), np.float32), np.zeros((240, 320), np.uint16), "dtype float32"),
    (np.zeros((240, 320, 3), np.uint8), np.zeros((240, 320), np.float32), "uint16"),
    (np.zeros((240, 320, 4), np.uint8), np.zeros((240, 320), np.uint16), "shape"),
])
def test_bad_inputs_are_one_line_input_errors(image, depth, match):
    vo = RGBDOdometry(SMALL)
    with pytest.raises(InputError, match=match) as exc:
        vo.track(image, depth)
    assert "\n" not in str(exc.value)


def test_bad_parameters_and_trajectories():
    with pytest.raises(InputError, match="Intrinsics"):
        RGBDOdometry((640, 480))
    with pytest.raises(InputError, match="must both be"):
        trajectory_error_mm(np.zeros((3, 3)), np.zeros((4, 3)))
    with pytest.raises(InputError, match="unknown scene"):
        make_vo_sequence("moon")
