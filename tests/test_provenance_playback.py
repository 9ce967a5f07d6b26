"""Frames the simulator rendered stay simulated wherever they go: replayed by a playback camera, read
by `labrun detect`, or stored by a run. A frame without the simulator's mark is a camera's (measured).

The mark is the sidecar's `"simulated": true` (labrun render, a run's frames from a simulated camera)
or, in a RealSense recording, the camera name sim/recording.py writes (read back through librealsense).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from suregrip.devices.depth_files import load_depth, made_by_simulator, save_depth
from suregrip.devices.playback import PlaybackCamera
from suregrip.devices.realsense_recording import SIMULATED_CAMERA_NAME, camera_name
from suregrip.devices.rgbd_recording import iter_rgbd_frames
from suregrip.geometry import Intrinsics
from suregrip.runner.bench import device_source
from suregrip.sim.rgbd_recording import write_rgbd_recording
from tests.conftest import REPO, labrun

RECORDING = REPO / "rigs" / "recordings" / "cone60.db3"     # written by `labrun record` of the simulated rig


def _camera_made_copy(frame: Path, dest: Path) -> Path:
    """The same depth and intrinsics as a camera would leave them: the sidecar without the simulator's mark."""
    image = load_depth(frame)
    return save_depth(dest, image.depth, image.intr, image.pose)


def test_the_simulators_recording_plays_back_as_a_simulated_camera():
    cam = PlaybackCamera([RECORDING])
    assert cam.simulated is True
    identity = cam.identify()
    assert "rendered by SureGrip's simulator" in identity
    assert device_source(cam, identity) == "simulated"


def test_a_recording_being_played_still_tells_its_camera_name(tmp_path):
    """librealsense refuses a second load of a file its pipelines' context holds: the name is asked
    in a context of its own, so a playback in progress (or one winding down) does not fail it."""
    intr = Intrinsics(64, 48, 50.0, 50.0, 31.5, 23.5, 0.001)
    path = tmp_path / "rgbd.db3"
    write_rgbd_recording(path, [np.full((48, 64, 3), 20 * i, np.uint8) for i in range(4)],
                         [np.full((48, 64), 400 + i, np.uint16) for i in range(4)], intr)
    frames = iter_rgbd_frames(path)
    next(frames)                                          # the pipeline is playing the file
    assert camera_name(path) == f"{SIMULATED_CAMERA_NAME} (RGB-D)"
    assert len(list(frames)) == 3                          # and the playback goes on undisturbed
    assert camera_name(path) == f"{SIMULATED_CAMERA_NAME} (RGB-D)"


def test_rendered_frames_are_simulated_and_a_cameras_frames_are_measured(tmp_path):
    rendered = tmp_path / "fig7.npy"
    assert labrun("render", "fig7", str(rendered), "--seed", "2").returncode == 0
    camera_made = _camera_made_copy(rendered, tmp_path / "camera" / "fig7.npy")
    assert made_by_simulator(rendered) and not made_by_simulator(camera_made)
    cam = PlaybackCamera([camera_made])
    assert cam.simulated is False and device_source(cam, cam.identify()) == "measured"
    assert np.array_equal(cam.capture(1)[0].depth, np.load(rendered))      # same pixels: only the mark differs

    sim, real = (json.loads(labrun("detect", str(p)).stdout) for p in (rendered, camera_made))
    assert sim["simulated"] is True and real["simulated"] is False
    assert [h["centroid_camera_mm"] for h in sim["handholds"]] == [h["centroid_camera_mm"] for h in real["handholds"]]
    table = labrun("detect", str(rendered), "--table")
    assert table.returncode == 0 and "SIMULATED frame" in table.stdout
    assert "SIMULATED" not in labrun("detect", str(camera_made), "--table").stdout


def _detect_protocol(tmp_path: Path) -> Path:
    text = (REPO / "protocols" / "detect_localize.yaml").read_text()
    assert "repetitions: 3" in text and "frames: 5" in text
    p = tmp_path / "detect_localize.yaml"
    p.write_text(text.replace("repetitions: 3", "repetitions: 1").replace("frames: 5", "frames: 2"))
    return p


def _manifest(out: Path) -> tuple[Path, dict]:
    (path,) = out.glob("*/*/manifest.json")
    return path.parent, json.loads(path.read_text())


def _playback_run(tmp_path: Path, name: str, frames: list[Path], protocol: Path) -> tuple[Path, dict, str, str]:
    pose = json.loads(frames[0].with_name(frames[0].name + ".json").read_text())["camera_pose"]
    rig = tmp_path / f"{name}.yaml"
    rig.write_text(f"name: {name}\ngripper: {REPO / 'rigs' / 'psg10.yaml'}\n"
                   f"camera: {{driver: playback, files: [{', '.join(str(f) for f in frames)}]}}\n"
                   f"camera_pose: {json.dumps(pose)}\n")
    check = labrun("validate", str(protocol), "--rig", str(rig))
    assert check.returncode == 0, check.stderr
    r = labrun(str(protocol), "--rig", str(rig), "--yes", "--seed", "1", "--out", str(tmp_path / name))
    assert r.returncode == 0, r.stderr[-2000:]
    return *_manifest(tmp_path / name), r.stdout, check.stdout


def test_a_run_that_replays_simulated_frames_is_a_simulated_run(tmp_path):
    protocol = _detect_protocol(tmp_path)
    r = labrun(str(protocol), "--yes", "--seed", "1", "--out", str(tmp_path / "sim"))
    assert r.returncode == 0, r.stderr[-2000:]
    sim_run, _ = _manifest(tmp_path / "sim")
    frames = sorted((sim_run / "samples").glob("trial*_depth*.npy"))
    assert len(frames) == 2
    # the simulated camera's frames carry the mark in their sidecars
    assert all(json.loads(f.with_name(f.name + ".json").read_text())["simulated"] is True for f in frames)

    run, manifest, stdout, validated = _playback_run(tmp_path, "replay", frames, protocol)
    assert "simulated camera (replays frames SureGrip's simulator rendered)" in validated
    assert manifest["simulated"] is True and manifest["source"] == "simulated"
    assert manifest["simulated_roles"] == ["camera"] and manifest["devices"]["camera"]["source"] == "simulated"
    assert "replays frames SureGrip's simulator rendered" in manifest["simulation_note"]
    assert "SIMULATED camera" in stdout                          # the run's own summary says so
    stored = sorted((run / "samples").glob("trial*_depth*.npy"))
    assert all(json.loads(f.with_name(f.name + ".json").read_text())["simulated"] is True for f in stored)

    copies = [_camera_made_copy(f, tmp_path / "camera" / f.name) for f in frames]
    run, manifest, stdout, validated = _playback_run(tmp_path, "camera", copies, protocol)
    assert validated.rstrip().endswith("(hardware)")
    assert manifest["simulated"] is False and manifest["source"] == "measured"
    assert manifest["simulated_roles"] == [] and manifest["simulation_note"] is None
    assert "SIMULATED" not in stdout
    stored = sorted((run / "samples").glob("trial*_depth*.npy"))
    assert all("simulated" not in json.loads(f.with_name(f.name + ".json").read_text()) for f in stored)
