"""`labrun rig check` and `labrun record` on the simulated rig, and their answers to bad rigs."""

from __future__ import annotations

import json

from tests.conftest import REPO, labrun


def test_sim_rig_check_answers_for_every_role():
    r = labrun("rig", "check", str(REPO / "rigs" / "sim.yaml"), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["rig"] == "sim" and out["simulated"] is True
    roles = {d["role"]: d for d in out["devices"]}
    assert set(roles) == {"camera", "gauge", "servo", "limb"}
    assert all(d["ok"] and d["error"] is None and d["identity"] for d in roles.values())
    cam = roles["camera"]["reading"]
    assert (cam["width"], cam["height"]) == (640, 480) and 384 <= cam["fx"] <= 385
    assert 0.9 < cam["valid_share"] <= 1.0
    assert "force_N" in roles["gauge"]["reading"]


def test_rig_check_table_is_readable():
    r = labrun("rig", "check", str(REPO / "rigs" / "sim.yaml"))
    assert r.returncode == 0 and "camera" in r.stdout and "valid_share" in r.stdout


def test_rig_check_of_a_missing_file_is_one_line():
    r = labrun("rig", "check", "rigs/nope.yaml")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "rig file not found" in r.stderr


def test_record_from_the_sim_camera_then_detect(tmp_path):
    out = tmp_path / "cone.db3"
    r = labrun("record", str(REPO / "rigs" / "sim.yaml"), str(out), "--frames", "2", "--scene", "cone60")
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:16] == b"SQLite format 3\x00"
    d = labrun("detect", str(out), "--frame", "1")
    assert d.returncode == 0, d.stderr
    holds = json.loads(d.stdout)["handholds"]
    assert len(holds) == 1 and holds[0]["GR"] >= 0.4


def test_record_refuses_a_bad_scene_and_suffix(tmp_path):
    r = labrun("record", str(REPO / "rigs" / "sim.yaml"), str(tmp_path / "x.db3"), "--scene", "moon")
    assert r.returncode == 2 and "not built in" in r.stderr and r.stderr.count("\n") == 1
    r = labrun("record", str(REPO / "rigs" / "sim.yaml"), str(tmp_path / "x.mp4"), "--frames", "1")
    assert r.returncode == 2 and ".db3" in r.stderr and r.stderr.count("\n") == 1
