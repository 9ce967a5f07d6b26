"""Analysis: the papers' tables and thresholds re-derived from results/paper, and from simulated runs."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from suregrip.analysis import thresholds as TH
from suregrip.analysis.analyse import DERIVE_KEYS, analyse, derive_json
from suregrip.analysis.model import RunData
from suregrip.errors import InputError
from suregrip.store.columns import COLUMNS
from suregrip.store.reading import load_runs
from tests.conftest import SEVEN_PROTOCOL_RUNS

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "results" / "paper"
PROTOCOLS = ["pull_cone", "finger_combinations", "detect_localize", "slope_cone60", "evaluate_samples",
             "grip_state"]


@pytest.fixture(scope="module")
def paper():
    return analyse(load_runs([PAPER]))


@pytest.fixture()
def paper_copy(tmp_path: Path) -> Path:
    dst = tmp_path / "paper"
    shutil.copytree(PAPER, dst, ignore=shutil.ignore_patterns("*.py", "*.md", "__pycache__"))
    return dst


def edit_csv(path: Path, fn) -> None:
    """Rewrite a trials.csv through fn (DataFrame → DataFrame, or None after editing in place)."""
    df = pd.read_csv(path, dtype={"fingers": str, "error": object})
    out = fn(df)
    (df if out is None else out).to_csv(path, index=False)


# results/paper -------------------------------------------------------------------------------

def test_paper_folders_are_run_folders():
    runs = load_runs([PAPER])
    assert sorted(r.protocol for r in runs) == sorted(PROTOCOLS)
    for r in runs:
        m = r.manifest
        assert m["source"] == "published" and m["simulated"] is False and m["citation"]
        assert m["status"] == "complete" and m["seed"] is None
        assert m["protocol"]["text"] is None and m["protocol"]["sha256"] is None
        assert {"trial", "rep", "status", "error", *COLUMNS[r.procedure]} <= set(r.trials.columns)


def test_build_is_reproducible(tmp_path: Path):
    subprocess.run([sys.executable, str(PAPER / "build.py"), str(tmp_path)], check=True, capture_output=True)
    for f in sorted(PAPER.glob("*/*")):
        assert (tmp_path / f.relative_to(PAPER)).read_bytes() == f.read_bytes(), f


def test_paper_thresholds(paper):
    t = paper.thresholds
    assert t["F_p_min_N"].value == pytest.approx(2.97)
    assert t["target_force_N"].value == pytest.approx(2.5 * 2.97)
    assert t["theta_s_min_deg"].value == 60
    assert t["GR_min"].value == pytest.approx(0.4)
    assert t["f_u_min"].value == 2
    assert t["GR_min"].note is None                       # the rule separates the sets
    lo, hi = t["W_th_grasp"].interval
    assert (lo, hi) == (0.58, 0.89) and lo < t["W_th_grasp"].value < hi
    lo, hi = t["W_th_release"].interval
    assert (lo, hi) == (0.76, 0.91) and lo < t["W_th_release"].value < hi
    assert t["W_th_grasp"].margin == pytest.approx(0.155)
    for name, published in (("theta_s_min_deg", 60), ("GR_min", 0.4), ("f_u_min", 2), ("F_p_min_N", 3)):
        assert t[name].published == published
    assert t["theta_s_min_theory_deg"].value is None      # the paper gives no α, μ_s


def test_paper_derive_json(paper):
    d = derive_json(paper)
    assert tuple(d) == DERIVE_KEYS
    assert d["theta_s_min_deg"] == 60 and d["GR_min"] == 0.4 and d["f_u_min"] == 2 and d["safety_factor"] == 2.5
    assert d["W_th_grasp_interval"] == [0.58, 0.89] and d["theta_s_min_theory_deg"] is None
    json.dumps(d)


def test_theta_follows_table_i_data(paper_copy: Path):
    """Not hard-coded: a weaker 60° cone at 0° moves θ_s,min up to 70°."""
    def weaken(df):
        df.loc[(df.surface_incline_deg == 60) & (df.pull_angle_deg == 0), "peak_force_N"] = 7.0
    edit_csv(paper_copy / "table_i" / "trials.csv", weaken)
    t = analyse(load_runs([paper_copy])).thresholds["theta_s_min_deg"]
    assert t.value == 70
    assert t.inputs["weakest_by_incline"][60.0]["mean_N"] == 7.0


def test_gr_fu_follow_table_ii_data(paper_copy: Path):
    """Not hard-coded: FC9 (f_u 2) below F* leaves f_u ≥ 3 as the tightest separating rule."""
    edit_csv(paper_copy / "table_ii" / "trials.csv", lambda df: df.__setitem__(
        "peak_force_N", np.where(df.trial == 9, 7.0, df.peak_force_N)))
    t = analyse(load_runs([paper_copy])).thresholds
    assert (t["GR_min"].value, t["f_u_min"].value) == (pytest.approx(0.4), 3)


def test_safety_factor_ranges(paper):
    t = paper.thresholds
    lo, hi = t["theta_s_min_deg"].sf_range                # 60° while 5.35 N < F* ≤ 11.75 N
    assert lo == pytest.approx(5.35 / 2.97) and hi == pytest.approx(11.75 / 2.97)
    lo, hi = t["GR_min"].sf_range                         # FC1 (6.43 N) out, FC2 (8.10 N) in
    assert lo == pytest.approx(6.43 / 2.97) and hi == pytest.approx(8.10 / 2.97)
    assert t["f_u_min"].sf_range[0] == pytest.approx(5.90 / 2.97)   # f_u ≥ 2 also while FC1 holds
    assert t["W_th_grasp"].sf_range == (0.0, math.inf)
    runs = load_runs([PAPER])
    assert analyse(runs, safety_factor=3.9).thresholds["theta_s_min_deg"].value == 60
    assert analyse(runs, safety_factor=4.0).thresholds["theta_s_min_deg"].value == 70
    assert analyse(runs, safety_factor=1.7).thresholds["theta_s_min_deg"].value == 50
    assert analyse(runs, safety_factor=2.0).thresholds["GR_min"].value == pytest.approx(0.3)


def test_table_i_reproduces_paper(paper):
    t = paper.tables["table_i"]
    wide = t.wide.set_index("θ_s [°]")
    assert wide.loc[50].tolist() == [5.35, 7.83, 8.40, 10.73]
    assert wide.loc[60].tolist() == [11.75, 15.15, 23.20, 17.75]
    assert wide.loc[70].tolist() == [20.75, 24.10, 33.13, 47.78]
    assert set(t.frame.columns) >= {"θ_s [°]", "θ_p [°]", "F_p mean [N]", "F_p SD [N]", "n"}
    assert (t.frame["n"] == 1).all() and any("published means only" in n for n in t.notes)


def test_table_ii_reproduces_paper(paper):
    f = paper.tables["table_ii"].frame
    assert f["Fingers"].tolist()[:4] == ["2,3,4", "1,2,5,6", "2,3,4,5", "6-10"]
    assert f["n_f"].tolist() == [3, 4, 4, 5, 5, 5, 6, 6, 7, 8, 10]
    assert f["n_u"].tolist() == [3, 3, 4, 0, 4, 5, 1, 4, 2, 3, 5]
    assert f["GR"].tolist() == [0.3, 0.4, 0.4, 0.5, 0.5, 0.5, 0.6, 0.6, 0.7, 0.8, 1.0]
    assert f["F_p mean [N]"].tolist() == [6.43, 8.10, 9.75, 5.58, 11.35, 11.40, 5.90, 10.73, 8.48, 9.20, 11.75]
    assert any("3 N" in n and "6.43" in n for n in paper.tables["table_ii"].notes)


def test_table_iii_computes_errors_with_notes(paper):
    t = paper.tables["table_iii"]
    f = t.frame[t.frame["Handhold"].isin([1, 2, 3, 4])].set_index("Handhold")
    assert f.loc[1, "Calc. dist. [mm]"] == pytest.approx(531.53, abs=0.01)      # printed: 529.66
    assert f.loc[3, "True dist. [mm]"] == pytest.approx(397.17, abs=0.01)       # printed in row 4
    assert f.loc[4, "True dist. [mm]"] == pytest.approx(518.99, abs=0.01)       # printed in row 3
    assert f["3-D error [mm]"].between(12, 15.1).all()
    assert f.loc[3, "3-D error [mm]"] == pytest.approx(15.06, abs=0.01)
    assert t.summary["error_3d_max_mm"] == pytest.approx(15.06, abs=0.01)
    notes = " | ".join(t.notes)
    assert "handholds 3 and 4 are swapped" in notes
    assert "529.66" in notes and "531.53" in notes
    assert "difference of the printed ranges" in notes
    assert list(t.frame["Handhold"].iloc[-2:]) == ["mean", "max"]


def test_table_iv_reproduces_paper(paper):
    t = paper.tables["table_iv"]
    f = t.frame[t.frame["Plane"].isin([1, 2, 3, 4, 5])]
    assert f["Dist. L [mm]"].round(2).tolist() == [65.51, 65.86, 66.65, 46.68, 62.41]
    assert f["Dist. R [mm]"].round(2).tolist() == [68.36, 67.58, 64.09, 43.26, 61.19]
    assert f["CAD dist. L [mm]"].round(2).tolist() == [67.69] * 5
    assert f["Pos. error L [mm]"].round(2).tolist() == [2.17, 1.83, 1.04, 21.0, 5.27]
    assert f["Pos. error R [mm]"].round(2).tolist() == [0.67, 0.11, 3.59, 24.43, 6.49]
    assert f["Slope error L [°]"].round(1).tolist() == [8.5, 5.4, 2.4, 9.9, 4.9]
    assert f["Slope error R [°]"].round(1).tolist() == [7.0, 3.2, 22.0, 20.3, 5.2]
    assert t.summary["pos_error_mean_without_outliers_mm"] == pytest.approx(2.65, abs=0.01)
    notes = " | ".join(t.notes)
    assert "difference of ranges" in notes and "±2.7 mm" in notes and "36.81" in notes
    assert "printed calc. distance" not in notes          # the printed distances agree with the coordinates


def test_samples_and_grip_state_tables(paper):
    s = paper.tables["samples"].frame.set_index("Sample")
    assert s["GR"].tolist() == [0.2, 0.3, 0.5] and s["f_u"].tolist() == [2, 3, 4]
    assert s["F_p mean [N]"].tolist() == [5.35, 6.47, 60.1]
    assert s["Verdict"].tolist() == ["unsuitable", "unsuitable", "suitable"]
    assert s["Agrees"].all() and s["Verdict by derived rule"].tolist() == s["Verdict"].tolist()
    g = paper.tables["grip_state"].frame.set_index("Case")
    assert g.loc["grasp_success", "W_min"] == 0.89 and np.isnan(g.loc["grasp_success", "W_max"])
    assert g.loc["grasp_fail", "W_max"] == 0.58 and (g["Decided right"] == "1/1").all()


# rules on constructed data ---------------------------------------------------------------------

def test_gr_fu_rule_without_separation():
    """A set with more fingers that holds less than one with fewer: no rule separates them."""
    gr = np.array([0.4, 0.5, 0.6])
    fu = np.array([3, 4, 5])
    rule = TH.gr_fu_rule(gr, fu, np.array([8.0, 5.0, 10.0]), 7.0)
    assert not rule.separates and rule.errors == 1
    assert rule.false_accepts == 0 and (rule.gr_min, rule.f_u_min) == (0.6, 5)


def pull_run(tmp: Path, rows: list[dict], name: str = "fc", **manifest) -> RunData:
    df = pd.DataFrame([{"trial": i + 1, "rep": 1, "status": "ok", "error": None, "surface": "cone",
                        "surface_incline_deg": 60, "pull_angle_deg": 0, **r} for i, r in enumerate(rows)])
    m = {"procedure": "pull", "protocol": {"name": name, "text": None}, "gripper": {"finger_count": 10}, **manifest}
    return RunData(tmp / name, m, df, "pull", name, True, "measured")


def test_gr_fu_no_separation_note(tmp_path: Path):
    rows = [{"fingers": f, "n_f": nf, "n_u": nu, "peak_force_N": p}
            for f, nf, nu, p in (("1,2,3,4", 4, 4, 8.0), ("1,2,3,4,5", 5, 5, 5.0), ("1-6", 6, 5, 10.0))]
    t = analyse([pull_run(tmp_path, rows)]).thresholds
    assert "no rule separates" in t["GR_min"].note and t["GR_min"].inputs["separates"] is False
    assert t["GR_min"].value == pytest.approx(0.6)


def test_w_overlap(tmp_path: Path):
    df = pd.DataFrame({"trial": [1, 2, 3, 4], "status": "ok", "case": ["grasp_success", "grasp_fail"] * 2,
                       "gripper": "closed", "W_min": [0.85, 0.2, 0.9, 0.3], "W_max": [0.99, 0.5, 0.99, 0.93]})
    run = RunData(tmp_path / "gs", {"procedure": "grip_state"}, df, "grip_state", "grip_state", True, "measured")
    res = analyse([run])
    t = res.thresholds["W_th_grasp"]
    assert t.overlap and t.value is None and t.interval == (0.93, 0.85) and t.margin < 0
    assert "overlap" in t.note
    assert res.thresholds["W_th_release"].value is None and "no data" in res.thresholds["W_th_release"].note
    d = derive_json(res)
    assert d["W_th_grasp"] is None and d["W_th_grasp_interval"] == [0.93, 0.85]
    assert d["theta_s_min_deg"] is None and d["GR_min"] is None and d["W_th_release_interval"] is None


# bad data ---------------------------------------------------------------------------------------

def test_missing_path_is_one_line(tmp_path: Path):
    with pytest.raises(InputError) as e:
        load_runs([tmp_path / "nope"])
    assert "nope" in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(InputError, match="no run folders"):
        load_runs([tmp_path])


def test_manifest_without_trials_is_reported(paper_copy: Path):
    (paper_copy / "table_iv" / "trials.csv").unlink()
    res = analyse(load_runs([paper_copy]))
    assert "table_iv" not in res.tables
    assert any("table_iv" in m and "no trials.csv" in m for m in res.messages)


def test_missing_column_names_folder(paper_copy: Path):
    edit_csv(paper_copy / "table_i" / "trials.csv", lambda df: df.drop(columns=["pull_angle_deg"]))
    with pytest.raises(InputError) as e:
        analyse(load_runs([paper_copy]))
    msg = str(e.value)
    assert "table_i" in msg and "pull_angle_deg" in msg and "\n" not in msg


def test_units_known_converted_unknown_refused(paper_copy: Path):
    csv = paper_copy / "table_i" / "trials.csv"
    edit_csv(csv, lambda df: df.rename(columns={"peak_force_N": "peak_force_kN"}))
    edit_csv(csv, lambda df: df.__setitem__("peak_force_kN", df["peak_force_kN"] / 1000))
    res = analyse(load_runs([paper_copy]))
    assert res.thresholds["theta_s_min_deg"].value == 60
    assert any("peak_force_kN" in m and "converted" in m for m in res.messages)
    edit_csv(csv, lambda df: df.rename(columns={"peak_force_kN": "peak_force_furlongs"}))
    with pytest.raises(InputError, match="unknown unit 'furlongs'"):
        analyse(load_runs([paper_copy]))


def test_non_numeric_value(paper_copy: Path):
    edit_csv(paper_copy / "table_ii" / "trials.csv", lambda df: df.__setitem__(
        "peak_force_N", df["peak_force_N"].astype(object).where(df.trial != 3, "lots")))
    with pytest.raises(InputError, match="'lots'.*not a number"):
        analyse(load_runs([paper_copy]))


def test_empty_run_and_published_not_pooled(paper_copy: Path, tmp_path: Path):
    edit_csv(paper_copy / "grip_state" / "trials.csv", lambda df: df.iloc[:0])
    res = analyse(load_runs([paper_copy]))
    assert "grip_state" not in res.tables and any("no ok trials" in m for m in res.messages)
    res = analyse([*load_runs([paper_copy]), pull_run(tmp_path, [{"fingers": "1-10", "n_f": 10, "n_u": 5,
                                                                  "peak_force_N": 12.0}])])
    assert any("published run(s) left out" in m for m in res.messages)


# simulated runs ---------------------------------------------------------------------------------

# protocol_runs (conftest): each protocol run once a session on the simulated rig, seed 1; the tests that read it
# share one xdist worker, so it is built once (make test: --dist loadgroup)

@pytest.mark.xdist_group(SEVEN_PROTOCOL_RUNS)
def test_simulated_runs(protocol_runs: dict[str, Path]):
    runs = load_runs([protocol_runs[p] for p in PROTOCOLS])          # map_wall's run is not one of these six
    assert sorted(r.protocol for r in runs) == sorted(PROTOCOLS)
    res = analyse(runs)
    assert set(res.tables) == {"table_i", "table_ii", "table_iii", "table_iv", "samples", "grip_state"}
    assert res.simulated and not res.published
    d = derive_json(res)
    # the simulated bench is calibrated on the papers' means, so it re-derives the papers' thresholds
    assert d["theta_s_min_deg"] == 60
    assert d["theta_s_min_theory_deg"] == pytest.approx(18 + math.degrees(math.atan(1 / 1.15)), abs=1e-4)
    assert d["GR_min"] == pytest.approx(0.4) and d["f_u_min"] == 2
    assert d["target_force_N"] == pytest.approx(2.5 * 5.5 * 1.62 / 3, abs=0.01)
    lo, hi = d["W_th_grasp_interval"]
    assert lo < d["W_th_grasp"] < hi and lo < 0.735 < hi       # the paper's W_th^grasp separates them too
    lo, hi = d["W_th_release_interval"]
    assert lo < d["W_th_release"] < hi and lo < 0.835 < hi     # and its W_th^release
    assert (res.tables["table_i"].frame["n"] == 4).all()
    assert res.tables["table_iii"].summary["error_3d_max_mm"] < 20
    assert res.tables["table_iv"].summary["slope_error_mean_deg"] < 10


@pytest.mark.xdist_group(SEVEN_PROTOCOL_RUNS)
def test_failed_trials_left_out_and_counted(protocol_runs: dict[str, Path], tmp_path: Path):
    src = protocol_runs["pull_cone"]
    dst = tmp_path / "pull_cone" / src.name
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("samples"))

    def fail(df):
        df.loc[df.trial.isin([1, 2]), ["status", "error"]] = ["failed", "no detachment"]
    edit_csv(dst / "trials.csv", fail)
    run, = load_runs([dst])
    assert run.n_failed == 2
    res = analyse([run])
    assert res.tables["table_i"].frame["n"].sum() == 46
    assert any("2 of 48 trial(s) failed" in m for m in res.messages)


def test_ten_thousand_pulls_give_each_cell_its_own_mean(tmp_path: Path):
    """A large run: every pull lands in its Table I cell (n, mean, SD as defined); the time is in benchmarks/."""
    rng = np.random.default_rng(0)
    n = 10_000
    rows = pd.DataFrame({"fingers": "1-10", "n_f": 10, "n_u": 5, "peak_force_N": rng.uniform(3, 40, n),
                         "surface_incline_deg": rng.choice([50, 60, 70], n),
                         "pull_angle_deg": rng.choice([0, 30, 60, 90], n)})
    run = pull_run(tmp_path, rows.to_dict("records"))
    table = analyse([run]).tables["table_i"].frame
    assert table["n"].sum() == n and len(table) == 12
    for _, cell in table.iterrows():
        got = rows[(rows.surface_incline_deg == cell["θ_s [°]"])
                   & (rows.pull_angle_deg == cell["θ_p [°]"])]["peak_force_N"].to_numpy()
        assert cell["n"] == len(got)
        assert cell["F_p mean [N]"] == pytest.approx(got.mean())
        assert cell["F_p SD [N]"] == pytest.approx(got.std(ddof=1))
