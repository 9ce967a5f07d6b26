"""The four grip-state cases separate on the simulated rig, and thresholds derived from one run classify another.

Margin floor: over seeds 1-20 the half-gap between the cases (W_min of held cases minus W_max of free ones,
over 2) was 0.263-0.313: a free limb's W stays ≲ 0.34 (VO noise of σ ≤ 0.1 mm differenced over 0.2 s,
against a 4 mm/s command), a caught one ≳ 0.86 (it stops within 0.3 mm). 0.2 leaves room for other seeds
while still failing if the cases drift towards each other (e.g. a velocity baseline or window change).
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from suregrip.gripstate.classify import classify
from tests.conftest import REPO, labrun

PROTOCOL = REPO / "protocols" / "grip_state.yaml"
MIN_HALF_GAP = 0.2
SETTLE = 10        # the protocol's window: the part-filled windows evaluate_trial leaves out of W_min / W_max


def _run(out: Path, seed: int) -> Path:
    r = labrun(str(PROTOCOL), "--yes", "--seed", str(seed), "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    dirs = [p for p in out.glob("*/*") if (p / "manifest.json").exists()]
    assert len(dirs) == 1, dirs
    return dirs[0]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("gripstate")
    return {"A": _run(base / "A", 11), "B": _run(base / "B", 12)}


def _half_gaps(trials: pd.DataFrame) -> dict[str, float]:
    ok = trials[trials["status"] == "ok"]
    lo = ok.groupby("case")["W_min"].min()
    hi = ok.groupby("case")["W_max"].max()
    return {"grasp": (lo["grasp_success"] - hi["grasp_fail"]) / 2,
            "release": (lo["release_fail"] - hi["release_success"]) / 2}


@pytest.mark.parametrize("name", ["A", "B"])
def test_cases_separate(runs, name):
    trials = pd.read_csv(runs[name] / "trials.csv")
    assert (trials["status"] == "ok").all() and len(trials) == 20
    assert trials.groupby("case").size().to_dict() == {c: 5 for c in
                                                       ("grasp_fail", "grasp_success", "release_fail",
                                                        "release_success")}
    gaps = _half_gaps(trials)
    print(f"\nrun {name}: half-gap grasp {gaps['grasp']:.3f}, release {gaps['release']:.3f}")
    assert gaps["grasp"] >= MIN_HALF_GAP and gaps["release"] >= MIN_HALF_GAP, gaps


def test_thresholds_from_one_run_classify_another(runs):
    r = labrun("derive", str(runs["A"]), "--json")
    assert r.returncode == 0, r.stderr[-2000:]
    th = json.loads(r.stdout)
    grasp, release = th["W_th_grasp"], th["W_th_release"]
    assert grasp is not None and release is not None
    lo, hi = th["W_th_grasp_interval"]
    assert lo < grasp < hi
    print(f"\nfrom run A: W_th_grasp {grasp:.4f} in ({lo}, {hi}), W_th_release {release:.4f} in "
          f"{tuple(th['W_th_release_interval'])}")

    trials = pd.read_csv(runs["B"] / "trials.csv")
    errors, margins = [], []
    for row in trials.itertuples():
        s = pd.read_parquet(runs["B"] / "samples" / f"trial{row.trial:04d}_gripstate.parquet")
        assert {"t_s", "v_des_mm_s", "v_vo_mm_s", "sigma2", "R", "W"} <= set(s.columns)
        d = classify(s["t_s"].to_numpy(), s["W"].to_numpy(), row.gripper, grasp, release, settle=SETTLE)
        margins.append(d.margin)
        print(f"trial {row.trial:2d} {row.case:15s} -> {d.outcome:15s} margin {d.margin:+.3f} "
              f"decided at {d.decision_time_s:.3f} s")
        if d.outcome != row.case:
            errors.append((row.trial, row.case, d.outcome))
        # the decisive statistic is the stored extreme (stored rounded to 4 decimals)
        assert d.statistic == pytest.approx(row.W_min if d.held else row.W_max, abs=5e-5)
    print(f"min margin {min(margins):+.3f}")
    assert errors == []
    assert min(margins) > 0       # every steady sample of every trial on the right side of its threshold
    assert min(margins) >= MIN_HALF_GAP / 2     # and clear of it: run B scatters less than half of A's gap
