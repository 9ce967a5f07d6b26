"""protocols/map_wall.yaml end to end on the sim rig: views -> frames, fused map (docs/contracts.md §4.7) -> handholds.

The simulated camera is moved to each view (SimCamera.move_to) and renders the 75° cone of
tests/test_terrain_map.py from there; the three views see every flank, so every finger is observed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from suregrip.devices.depth_files import load_depth
from suregrip.devices.terrain_files import load_map, read_poses
from suregrip.store.columns import BASE_COLUMNS, COLUMNS
from tests.conftest import REPO, labrun

PROTOCOL = REPO / "protocols" / "map_wall.yaml"


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("map_wall")
    r = labrun(str(PROTOCOL), "--yes", "--seed", "3", "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    dirs = [p for p in out.glob("*/*") if (p / "manifest.json").exists()]
    assert len(dirs) == 1, dirs
    return dirs[0]


def test_validate_passes():
    r = labrun("validate", str(PROTOCOL))
    assert r.returncode == 0, r.stderr
    assert "map" in r.stdout + r.stderr


def test_trials_have_one_fully_observed_handhold_on_the_cone_axis(run):
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["procedure"] == "map"
    df = pd.read_csv(run / "trials.csv")
    assert list(df.columns[: len(BASE_COLUMNS + COLUMNS["map"])]) == BASE_COLUMNS + COLUMNS["map"]
    assert sorted(df["trial"]) == [1, 2] and (df["status"] == "ok").all()
    for _, row in df.iterrows():                      # one hold per trial: the cone at the world origin
        assert row["handhold"] == 1
        assert np.hypot(row["x_mm"], row["y_mm"]) < 1.5, row
        assert abs(row["z_mm"] - 50.0) < 1.5, row     # the cone's top, 50 mm proud of the wall
        assert row["n_unobserved"] == 0
        assert row["GR"] == 1.0 and row["f_u"] == 5 and bool(row["suitable"])
        assert 1 <= row["views_min"] <= row["views_max"] == 3


def test_samples_hold_view_frames_poses_and_the_map(run):
    samples = run / "samples"
    for trial in (1, 2):
        stem = f"trial{trial:04d}"
        poses = read_poses(samples / f"{stem}_poses.json")
        assert [p.name for p, _ in poses] == [f"{stem}_view{i:02d}.npy" for i in range(3)]
        eyes = [pose.position_mm.tolist() for _, pose in poses]
        assert eyes == [[-200.0, 0.0, 420.0], [200.0, 0.0, 420.0], [0.0, -200.0, 420.0]]
        for path, pose in poses:
            image = load_depth(path)                  # the frame's sidecar: intrinsics and the same pose
            assert image.depth.dtype == np.uint16 and image.depth.shape == (480, 640)
            assert (image.depth > 0).mean() > 0.9
            np.testing.assert_allclose(image.pose.rotation, pose.rotation)
            # the optical axis goes through the hold at the origin
            axis = pose.rotation[:, 2]
            t = -pose.position_mm[2] / axis[2]
            assert np.linalg.norm(pose.position_mm + t * axis) < 1e-6
        side = json.loads((samples / f"{stem}_map.npy.json").read_text())
        assert side["kind"] == "heightmap" and side["cell_mm"] == 1.0
        assert side["origin_mm"] == [-150.0, 150.0]   # bounds_mm [-150, 150, -150, 150]: top-left cell centre
        assert side["views"] == f"{stem}_map.views.npy" and (samples / side["views"]).is_file()
        tmap = load_map(samples / f"{stem}_map.npy")
        assert tmap.relief_mm.dtype == np.float32 and tmap.shape == (301, 301)
        assert tmap.views.max() == 3
        assert tmap.relief_mm[tmap.cell_of(0.0, 0.0)] == pytest.approx(50.0, abs=1.5)
        assert tmap.relief_mm[tmap.cell_of(-120.0, 120.0)] == pytest.approx(0.0, abs=1.5)   # bare wall


def test_labrun_detect_on_a_stored_map_finds_the_same_hold(run):
    r = labrun("detect", str(run / "samples" / "trial0001_map.npy"))
    assert r.returncode == 0, r.stderr
    holds = json.loads(r.stdout)["handholds"]
    assert len(holds) == 1 and holds[0]["unobserved_fingers"] == 0
    row = pd.read_csv(run / "trials.csv").iloc[0]
    np.testing.assert_allclose(holds[0]["centroid_world_mm"], row[["x_mm", "y_mm", "z_mm"]].astype(float), atol=0.1)


def test_a_view_looking_away_from_the_wall_is_one_line_at_validation(tmp_path):
    text = PROTOCOL.read_text()
    old = "- {eye_mm: [200, 0, 420], target_mm: [0, 0, 0]}"
    assert old in text
    bad = tmp_path / "map_wall.yaml"
    bad.write_text(text.replace(old, "- {eye_mm: [200, 0, 420], target_mm: [200, 0, 900]}"))
    r = labrun("validate", str(bad))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    line = lines[0]
    n = next(i for i, x in enumerate(bad.read_text().splitlines(), 1) if "target_mm: [200, 0, 900]" in x)
    assert f"{bad}:{n}:" in line and "procedure.views[1].target_mm" in line, line
    assert "away from square to the wall" in line and "Traceback" not in r.stderr


def test_a_camera_behind_the_wall_is_one_line_at_validation(tmp_path):
    bad = tmp_path / "map_wall.yaml"
    bad.write_text(PROTOCOL.read_text().replace("eye_mm: [0, -200, 420]", "eye_mm: [0, -200, -420]"))
    r = labrun("validate", str(bad))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "procedure.views[2].eye_mm" in r.stderr and "not in front of the wall" in r.stderr


def test_views_that_miss_the_hold_fail_the_trial_with_the_reason(tmp_path):
    """All views look at bare wall 400 mm to the right of the cone: a map, but no handhold on it."""
    text = PROTOCOL.read_text().replace("repetitions: 2", "repetitions: 1")
    text = text.replace("bounds_mm: [-150, 150, -150, 150]", "bounds_mm: [450, 650, -100, 100]")
    bad = tmp_path / "map_wall.yaml"
    bad.write_text(text.replace("target_mm: [0, 0, 0]", "target_mm: [550, 0, 0]")
                   .replace("eye_mm: [-200, 0, 420]", "eye_mm: [350, 0, 420]")
                   .replace("eye_mm: [200, 0, 420]", "eye_mm: [750, 0, 420]")
                   .replace("eye_mm: [0, -200, 420]", "eye_mm: [550, -200, 420]"))
    out = tmp_path / "out"
    r = labrun(str(bad), "--yes", "--out", str(out))
    assert r.returncode == 1 and "--retry-failed" in r.stderr, r.stderr[-2000:]   # a trial failed: exit 1
    run = next(out.glob("*/*/manifest.json")).parent
    df = pd.read_csv(run / "trials.csv")
    assert df["status"].tolist() == ["failed"]
    assert "no handhold found on the map" in df["error"].iloc[0]
    assert (run / "samples" / "trial0001_map.npy").is_file()      # the map is kept for a look


def test_a_camera_the_rig_cannot_move_needs_the_operator(run, tmp_path):
    """A real camera has no move_to: with --yes nobody places it at the views, so the trial fails and says why."""
    frames = sorted((run / "samples").glob("trial0001_view*.npy"))
    rig = tmp_path / "playback.yaml"
    rig.write_text("name: playback\ngripper: " + str(REPO / "rigs" / "psg10.yaml") + "\n"
                   "camera: {driver: playback, files: [" + ", ".join(str(f) for f in frames) + "]}\n")
    bad = tmp_path / "map_wall.yaml"
    bad.write_text(PROTOCOL.read_text().replace("repetitions: 2", "repetitions: 1"))
    out = tmp_path / "out"
    r = labrun(str(bad), "--rig", str(rig), "--yes", "--out", str(out))
    assert r.returncode == 1 and "--retry-failed" in r.stderr, r.stderr[-2000:]   # a trial failed: exit 1
    df = pd.read_csv(next(out.glob("*/*/trials.csv")))
    assert df["status"].tolist() == ["failed"]
    assert "cannot be moved by the rig and --yes skips the operator" in df["error"].iloc[0]
