"""Grip-state trials judged by the built-in visual odometry on the hand-eye camera's frames.

The simulated hand-eye camera renders the textured wall from wherever the simulated limb really is,
so a hooked gripper (the limb stays within its compliance) shows as W near 1 and a free one near 0,
through the same odometry a D435i's colour + depth frames would go through.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from tests.conftest import REPO, labrun


def _short_protocol(tmp_path: Path) -> Path:
    """grip_state.yaml with camera odometry, one trial per case and a 2 s move at 15 Hz (CI time)."""
    text = (REPO / "protocols" / "grip_state.yaml").read_text()
    for old, new in (("repetitions: 5", "repetitions: 1"), ("duration_s: 5.0", "duration_s: 2.0"),
                     ("move_mm: [0.0, 20.0, 0.0]", "move_mm: [0.0, 8.0, 0.0]")):
        assert old in text
        text = text.replace(old, new)
    text = text.replace("  window: 10", "  odometry: camera\n  window: 10")
    p = tmp_path / "grip_state_vo.yaml"
    p.write_text(text)
    return p


def test_hand_eye_visual_odometry_separates_the_four_cases(tmp_path):
    r = labrun("run", str(_short_protocol(tmp_path)), "--rig", str(REPO / "rigs" / "sim-hand-eye.yaml"),
               "--yes", "--seed", "2", "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr[-2000:]
    (run,) = [p for p in (tmp_path / "out").glob("*/*") if (p / "manifest.json").exists()]
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["simulated_roles"][0] == "camera"
    df = pd.read_csv(run / "trials.csv").set_index("case")
    assert (df["status"] == "ok").all(), df["error"]
    assert (df["decision"] == df.index).all()
    held = df.loc[["grasp_success", "release_fail"]]
    free = df.loc[["grasp_fail", "release_success"]]
    assert held["W_min"].min() > 0.9 and free["W_max"].max() < 0.3
    free_trial = int(df.loc["grasp_fail", "trial"])                          # a free limb, seen by VO
    s = pd.read_parquet(run / "samples" / f"trial{free_trial:04d}_gripstate.parquet")
    moving = s["v_des_mm_s"] > 1
    assert abs(s.loc[moving, "v_vo_mm_s"].median() - s.loc[moving, "v_des_mm_s"].median()) < 0.5
    assert (s["sigma2"].dropna() > 0).all()


def test_camera_odometry_needs_a_colour_camera(tmp_path):
    r = labrun("validate", str(_short_protocol(tmp_path)), "--rig", str(REPO / "rigs" / "sim.yaml"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert "sim.yaml" in r.stderr and "camera odometry" in r.stderr and "hand_eye: true" in r.stderr
