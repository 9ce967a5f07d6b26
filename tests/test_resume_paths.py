"""`labrun resume` of something that is not a run folder: one line that says what it is and what to give."""

from __future__ import annotations

from tests.conftest import labrun


def _one_line(r) -> str:
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    return lines[0]


def test_a_path_that_does_not_exist(tmp_path):
    line = _one_line(labrun("resume", str(tmp_path / "no" / "such" / "folder")))
    assert "does not exist" in line and "no manifest.json" not in line
    assert "run folder" in line and "results/pull_cone/" in line


def test_a_file(tmp_path):
    f = tmp_path / "trials.csv"
    f.write_text("trial\n1\n")
    line = _one_line(labrun("resume", str(f)))
    assert "is a file" in line and "no manifest.json" not in line and "results/pull_cone/" in line


def test_a_folder_without_a_manifest_keeps_its_message(tmp_path):
    line = _one_line(labrun("resume", str(tmp_path)))
    assert "not a run folder (no manifest.json)" in line
