"""The runner end to end on the simulated rig: every protocol, reproducibility, crash and resume."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from suregrip.protocol.design import expand
from suregrip.protocol.loading import load_protocol
from suregrip.store.columns import BASE_COLUMNS, COLUMNS
from tests.conftest import REPO, labrun
from tests.prompted import PromptedRun, trial_ends

PROTOCOLS = sorted((REPO / "protocols").glob("*.yaml"))
EXPECTED_TRIALS = {"pull_cone": 48, "finger_combinations": 44, "grip_state": 20}


def _run_dir(out: Path) -> Path:
    dirs = [p for p in out.glob("*/*") if (p / "manifest.json").exists()]
    assert len(dirs) == 1, dirs
    return dirs[0]


@pytest.mark.parametrize("protocol", PROTOCOLS, ids=[p.stem for p in PROTOCOLS])
def test_each_protocol_runs_on_the_sim_rig(tmp_path, protocol):
    r = labrun(str(protocol), "--yes", "--seed", "7", "--out", str(tmp_path))
    run = _run_dir(tmp_path)
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["simulated"] is True and manifest["seed"] == 7
    assert manifest["source"] == "simulated" and manifest["software"]["version"]
    assert manifest["protocol"]["sha256"] and "git_commit" in manifest["software"]
    df = pd.read_csv(run / "trials.csv")
    kind = manifest["procedure"]
    assert set(BASE_COLUMNS + COLUMNS[kind]) <= set(df.columns)
    loaded = load_protocol(protocol)
    n = len(expand(loaded.model, 7))
    assert sorted(df["trial"].unique()) == list(range(1, n + 1))
    if protocol.stem in EXPECTED_TRIALS:
        assert n == EXPECTED_TRIALS[protocol.stem]
    assert (df["status"] == "ok").mean() >= 0.9, df[df["status"] != "ok"][["trial", "error"]]
    # labrun exits 1 when a trial failed, and says how to redo it
    assert r.returncode == (0 if (df["status"] == "ok").all() else 1), r.stderr[-2000:]
    if r.returncode:
        assert "--retry-failed" in r.stderr
    assert any((run / "samples").iterdir())
    if kind in ("detect", "slope", "evaluate", "map"):
        _stored_frames_read_back(run)


def _stored_frames_read_back(run: Path) -> None:
    """`labrun detect` reads a stored frame (or map) as it is, without flags, and finds what the trial found."""
    stored = sorted((run / "samples").glob("*.handholds.json"))
    assert stored, "a detect-type trial stores what it found beside its frame"
    for found in (stored[0], stored[-1]):
        doc = json.loads(found.read_text())
        frame = found.with_name(doc["frame"])
        r = labrun("detect", str(frame))
        assert r.returncode == 0, r.stderr[-2000:]
        again = json.loads(r.stdout)
        assert len(again["handholds"]) == len(doc["handholds"])
        key = "centroid_world_mm" if doc["handholds"] and doc["handholds"][0].get("centroid_world_mm") else \
            "centroid_camera_mm"
        for a, b in zip(again["handholds"], doc["handholds"], strict=True):
            assert a[key] == pytest.approx(b[key], abs=0.5)


def test_pull_cone_follows_table_one(tmp_path):
    r = labrun(str(REPO / "protocols" / "pull_cone.yaml"), "--yes", "--seed", "1", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr[-2000:]
    df = pd.read_csv(_run_dir(tmp_path) / "trials.csv")
    means = df.groupby(["surface_incline_deg", "pull_angle_deg"])["peak_force_N"].mean()
    assert means[(70, 90)] > means[(60, 0)] > means[(50, 0)]      # steeper holds more (paper Table I)
    assert abs(means[(60, 0)] - 11.75) < 0.25 * 11.75
    order = df.sort_values("trial")["surface_incline_deg"].tolist()
    assert sum(a != b for a, b in zip(order, order[1:], strict=False)) == 2  # cone changed only twice


def test_same_seed_same_order_and_data(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        r = labrun(str(REPO / "protocols" / "finger_combinations.yaml"), "--yes", "--seed", "5", "--out", str(out))
        assert r.returncode == 0, r.stderr[-2000:]
    da = pd.read_csv(_run_dir(a) / "trials.csv")
    db = pd.read_csv(_run_dir(b) / "trials.csv")
    pd.testing.assert_frame_equal(da, db)
    c = tmp_path / "c"
    labrun(str(REPO / "protocols" / "finger_combinations.yaml"), "--yes", "--seed", "6", "--out", str(c))
    dc = pd.read_csv(_run_dir(c) / "trials.csv")
    # blocked by finger set: the sets run in the protocol's order whatever the seed; the seed shuffles the
    # repetitions within each block
    assert da["fingers"].tolist() == dc["fingers"].tolist()
    assert da["rep"].tolist() != dc["rep"].tolist()


@pytest.mark.parametrize("kill_after", [1, 9, 23, 40])
def test_sigkill_then_resume_loses_nothing_and_repeats_nothing(tmp_path, kill_after):
    """A real child process killed with SIGKILL at the prompt after `kill_after` trials, then resumed."""
    protocol = REPO / "protocols" / "pull_cone.yaml"
    out = tmp_path / "out"
    child = PromptedRun([str(protocol), "--seed", "3", "--out", str(out)], cwd=REPO)
    try:
        child.answer_until(lambda: trial_ends(out) >= kill_after, f"{kill_after} trials")
    finally:
        child.kill()
    run = next(out.glob("*/*/journal.jsonl")).parent
    assert json.loads((run / "manifest.json").read_text())["status"] == "running"     # it really died
    before = pd.read_csv(run / "trials.csv")
    assert sorted(before["trial"]) == list(range(1, kill_after + 1))    # killed where the test chose
    r = labrun("resume", str(run), "--yes")
    assert r.returncode == 0, r.stderr[-2000:]
    df = pd.read_csv(run / "trials.csv")
    assert sorted(df["trial"]) == list(range(1, 49))                    # exactly the design, none twice
    assert json.loads((run / "manifest.json").read_text())["status"] == "complete"
    # trials recorded before the kill are kept as they were
    merged = before.merge(df, on="trial", suffixes=("_before", "_after"))
    assert len(merged) == kill_after and (merged["peak_force_N_before"] == merged["peak_force_N_after"]).all()
    # and the resumed run has the data an uninterrupted run with that seed has
    clean = tmp_path / "clean"
    r = labrun(str(protocol), "--rig", str(REPO / "rigs" / "sim.yaml"), "--yes", "--seed", "3", "--out", str(clean))
    assert r.returncode == 0, r.stderr[-2000:]
    ref = pd.read_csv(_run_dir(clean) / "trials.csv")
    pd.testing.assert_series_equal(df["peak_force_N"].reset_index(drop=True),
                                   ref["peak_force_N"].reset_index(drop=True))


def _killed_pull_run(tmp_path, n_trials: int) -> tuple[Path, Path, str]:
    """A copy of pull_cone.yaml run at a terminal and killed after n_trials: (protocol file, run folder, its text)."""
    proto = tmp_path / "pull.yaml"
    text = (REPO / "protocols" / "pull_cone.yaml").read_text()
    proto.write_text(text)
    out = tmp_path / "out"
    child = PromptedRun([str(proto), "--rig", str(REPO / "rigs" / "sim.yaml"), "--out", str(out)], cwd=REPO)
    try:
        child.answer_until(lambda: trial_ends(out) >= n_trials, f"{n_trials} trial(s)")
    finally:
        child.kill()
    return proto, next(out.glob("*/*/manifest.json")).parent, text


def test_resume_refuses_a_changed_protocol(tmp_path):
    proto, run, _ = _killed_pull_run(tmp_path, 1)
    proto.write_text(proto.read_text().replace("timeout_s: 30", "timeout_s: 40"))
    r = labrun("resume", str(run), "--yes")
    assert r.returncode == 2 and "changed" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = labrun("resume", str(run), "--yes", "--force")
    assert r.returncode == 0, r.stderr[-2000:]
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["protocol"]["text"] == proto.read_text()           # the file the run went on with


def test_a_forced_resume_keeps_the_trials_that_ran(tmp_path):
    """--force takes an edited protocol only when every finished trial keeps its conditions; the manifest then
    describes the edited design, and the journal keeps the text the run started with."""
    proto, run, text = _killed_pull_run(tmp_path, 3)
    journal = (run / "journal.jsonl").read_bytes()
    # a new first block moves every trial: trial 1 (50°) would become a 40° trial
    proto.write_text(text.replace("[50, 60, 70]", "[40, 50, 60, 70]"))
    r = labrun("resume", str(run), "--yes", "--force")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr[-2000:]
    (line,) = r.stderr.strip().splitlines()
    assert f"{proto}: the edited protocol would make trial 1 surface_incline_deg=40" in line
    assert "start a new run" in line
    assert (run / "journal.jsonl").read_bytes() == journal                # the run is as it was
    # so would other repetitions in a shuffled order, or a changed fixed value
    for edit in (("kind: blocked\n  by: surface_incline_deg", "kind: randomised"), ('"1-10"', '"1-5"')):
        proto.write_text(text.replace(*edit))
        r = labrun("resume", str(run), "--yes", "--force")
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr[-2000:]
    # a last block added to a blocked design keeps the trials that ran
    proto.write_text(text.replace("[50, 60, 70]", "[50, 60, 70, 80]"))
    r = labrun("resume", str(run), "--yes", "--force")
    assert r.returncode == 0, r.stderr[-2000:]
    df = pd.read_csv(run / "trials.csv")
    assert sorted(df["trial"]) == list(range(1, 65))
    assert (df.groupby(["surface_incline_deg", "pull_angle_deg"]).size() == 4).all()   # every cell 4 times
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["n_trials"] == 64 and manifest["protocol"]["text"] == proto.read_text()
    assert "80" in manifest["calibration_note"]
    (resume,) = [json.loads(x) for x in (run / "journal.jsonl").read_text().splitlines() if '"resume"' in x]
    assert resume["protocol_was"]["text"] == text


def test_ctrl_c_marks_the_trial_aborted_and_leaves_the_run_resumable(tmp_path):
    out = tmp_path / "out"
    child = PromptedRun([str(REPO / "protocols" / "pull_cone.yaml"), "--out", str(out)], cwd=REPO)
    try:
        child.answer_until(lambda: trial_ends(out) >= 3, "three trials")
        code = child.interrupt()
    finally:
        if child.child.poll() is None:
            child.kill()
    err = child.output
    assert code == 130, err[-2000:]
    assert "labrun resume" in err and "Traceback" not in err
    run = next(out.glob("*/*/manifest.json")).parent
    assert json.loads((run / "manifest.json").read_text())["status"] == "aborted"
    events = [json.loads(x) for x in (run / "journal.jsonl").read_text().splitlines()]
    assert any(e["event"] == "trial_end" and e["row"]["status"] == "aborted" for e in events)
    r = labrun("resume", str(run), "--yes")
    assert r.returncode == 0, r.stderr[-2000:]
    assert sorted(pd.read_csv(run / "trials.csv")["trial"]) == list(range(1, 49))


def test_a_second_writer_is_refused_while_the_run_goes_on(tmp_path):
    """A resume of a run that is still going refuses with one line naming the pid; the run ends exactly once."""
    out = tmp_path / "out"
    child = PromptedRun([str(REPO / "protocols" / "pull_cone.yaml"), "--seed", "2", "--out", str(out)], cwd=REPO)
    try:
        child.answer_until(lambda: trial_ends(out) >= 2, "two trials")
        run = next(out.glob("*/*/manifest.json")).parent
        writer = json.loads((run / "manifest.json").read_text())["writer"]
        assert writer["pid"] == child.child.pid and writer["heartbeat"]
        for _ in range(2):
            r = labrun("resume", str(run), "--yes")
            assert r.returncode == 2, r.stderr[-2000:]
            assert r.stderr.strip().splitlines() == [
                f"labrun: error: {run}: another labrun (pid {child.child.pid} on {writer['host']}, since "
                f"{writer['since']}) is writing this run; wait for it to end or stop it, then labrun resume it"]
        assert child.finish() == 0, child.output[-2000:]
    finally:
        if child.child.poll() is None:
            child.kill()
    events = [json.loads(x) for x in (run / "journal.jsonl").read_text().splitlines()]
    ends = [e["trial"] for e in events if e["event"] == "trial_end"]
    assert sorted(ends) == list(range(1, 49))                           # every trial once, none twice
    assert not any(e["event"] == "resume" for e in events)
    assert json.loads((run / "manifest.json").read_text())["status"] == "complete"


def test_resume_from_another_directory_and_an_edited_seed_is_refused(tmp_path):
    """The manifest holds absolute paths, so a run started with relative ones resumes from anywhere."""
    out = tmp_path / "out"
    child = PromptedRun(["protocols/finger_combinations.yaml", "--rig", "rigs/sim.yaml", "--seed", "4",
                         "--out", str(out)], cwd=REPO)
    try:
        child.answer_until(lambda: trial_ends(out) >= 5, "five trials")
    finally:
        child.kill()
    run = next(out.glob("*/*/manifest.json")).parent
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    manifest = json.loads((run / "manifest.json").read_text())
    (run / "manifest.json").write_text(json.dumps({**manifest, "seed": 5}))
    r = labrun("resume", str(run), "--yes", cwd=elsewhere)
    assert r.returncode == 2 and "seed 5 is not the seed 4 the run started with" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    (run / "manifest.json").write_text(json.dumps(manifest))
    r = labrun("resume", str(run), "--yes", cwd=elsewhere)
    assert r.returncode == 0, r.stderr[-2000:]
    assert sorted(pd.read_csv(run / "trials.csv")["trial"]) == list(range(1, 45))
