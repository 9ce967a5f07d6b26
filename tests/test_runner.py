"""The runner end to end on the simulated rig: every protocol, reproducibility, crash and resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from suregrip.protocol.design import expand
from suregrip.protocol.loading import load_protocol
from suregrip.store.columns import BASE_COLUMNS, COLUMNS
from tests.conftest import REPO, labrun

PROTOCOLS = sorted((REPO / "protocols").glob("*.yaml"))
EXPECTED_TRIALS = {"pull_cone": 48, "finger_combinations": 44, "grip_state": 20}


def _run_dir(out: Path) -> Path:
    dirs = [p for p in out.glob("*/*") if (p / "manifest.json").exists()]
    assert len(dirs) == 1, dirs
    return dirs[0]


@pytest.mark.parametrize("protocol", PROTOCOLS, ids=[p.stem for p in PROTOCOLS])
def test_each_protocol_runs_on_the_sim_rig(tmp_path, protocol):
    t0 = time.monotonic()
    r = labrun(str(protocol), "--yes", "--seed", "7", "--out", str(tmp_path))
    elapsed = time.monotonic() - t0
    assert r.returncode == 0, r.stderr[-2000:]
    assert elapsed < 60
    run = _run_dir(tmp_path)
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["simulated"] is True and manifest["seed"] == 7
    assert manifest["source"] == "measured" and manifest["software"]["version"]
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
    assert any((run / "samples").iterdir())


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
    assert da["fingers"].tolist() != dc["fingers"].tolist()


def _slow_rig(tmp_path: Path) -> Path:
    rig = tmp_path / "slow-sim.yaml"
    text = (REPO / "rigs" / "sim.yaml").read_text()
    rig.write_text(text.replace("pace_s: 0.0", "pace_s: 0.04") if "pace_s:" in text else text + "\npace_s: 0.04\n")
    gripper = REPO / "rigs" / "psg10.yaml"
    (tmp_path / "psg10.yaml").write_text(gripper.read_text())
    return rig


@pytest.mark.parametrize("kill_after", [1, 9, 23, 40])
def test_sigkill_then_resume_loses_nothing_and_repeats_nothing(tmp_path, kill_after):
    """A real child process killed with SIGKILL after `kill_after` trials, then resumed."""
    protocol = REPO / "protocols" / "pull_cone.yaml"
    rig = _slow_rig(tmp_path)
    out = tmp_path / "out"
    exe = Path(sys.executable).with_name("labrun")
    child = subprocess.Popen([str(exe), str(protocol), "--rig", str(rig), "--yes", "--seed", "3", "--out", str(out)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=REPO)
    try:
        deadline = time.monotonic() + 60
        journal = None
        while time.monotonic() < deadline:
            found = list(out.glob("*/*/journal.jsonl"))
            if found:
                journal = found[0]
                ends = journal.read_text().count('"trial_end"')
                if ends >= kill_after:
                    break
            time.sleep(0.005)
        os.kill(child.pid, signal.SIGKILL)
    finally:
        child.wait(timeout=30)
    assert journal is not None
    run = journal.parent
    assert json.loads((run / "manifest.json").read_text())["status"] == "running"     # it really died
    before = pd.read_csv(run / "trials.csv") if (run / "trials.csv").exists() else pd.DataFrame()
    r = labrun("resume", str(run), "--yes")
    assert r.returncode == 0, r.stderr[-2000:]
    df = pd.read_csv(run / "trials.csv")
    assert sorted(df["trial"]) == list(range(1, 49))                    # exactly the design, none twice
    assert json.loads((run / "manifest.json").read_text())["status"] == "complete"
    # trials recorded before the kill are kept as they were
    if len(before):
        merged = before.merge(df, on="trial", suffixes=("_before", "_after"))
        assert (merged["peak_force_N_before"] == merged["peak_force_N_after"]).all()
    # and the resumed run has the data an uninterrupted run with that seed has
    clean = tmp_path / "clean"
    r = labrun(str(protocol), "--rig", str(REPO / "rigs" / "sim.yaml"), "--yes", "--seed", "3", "--out", str(clean))
    assert r.returncode == 0, r.stderr[-2000:]
    ref = pd.read_csv(_run_dir(clean) / "trials.csv")
    pd.testing.assert_series_equal(df["peak_force_N"].reset_index(drop=True),
                                   ref["peak_force_N"].reset_index(drop=True))


def test_resume_refuses_a_changed_protocol(tmp_path):
    proto = tmp_path / "pull.yaml"
    proto.write_text((REPO / "protocols" / "pull_cone.yaml").read_text())
    rig = _slow_rig(tmp_path)
    out = tmp_path / "out"
    exe = Path(sys.executable).with_name("labrun")
    child = subprocess.Popen([str(exe), str(proto), "--rig", str(rig), "--yes", "--out", str(out)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=REPO)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list(out.glob("*/*/trials.csv")):
        time.sleep(0.01)
    os.kill(child.pid, signal.SIGKILL)
    child.wait(timeout=30)
    run = next(out.glob("*/*/manifest.json")).parent
    proto.write_text(proto.read_text().replace("repetitions: 4", "repetitions: 5"))
    r = labrun("resume", str(run), "--yes")
    assert r.returncode == 2 and "changed" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = labrun("resume", str(run), "--yes", "--force")
    assert r.returncode == 0, r.stderr[-2000:]


def test_ctrl_c_marks_the_trial_aborted_and_leaves_the_run_resumable(tmp_path):
    rig = _slow_rig(tmp_path)
    out = tmp_path / "out"
    exe = Path(sys.executable).with_name("labrun")
    child = subprocess.Popen([str(exe), str(REPO / "protocols" / "pull_cone.yaml"), "--rig", str(rig), "--yes",
                              "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        j = list(out.glob("*/*/journal.jsonl"))
        if j and j[0].read_text().count('"trial_end"') >= 3:
            break
        time.sleep(0.01)
    child.send_signal(signal.SIGINT)
    _, err = child.communicate(timeout=30)
    assert child.returncode == 130, err
    assert "labrun resume" in err and "Traceback" not in err
    run = next(out.glob("*/*/manifest.json")).parent
    assert json.loads((run / "manifest.json").read_text())["status"] == "aborted"
    events = [json.loads(x) for x in (run / "journal.jsonl").read_text().splitlines()]
    assert any(e["event"] == "trial_end" and e["row"]["status"] == "aborted" for e in events)
    r = labrun("resume", str(run), "--yes")
    assert r.returncode == 0, r.stderr[-2000:]
    assert sorted(pd.read_csv(run / "trials.csv")["trial"]) == list(range(1, 49))
