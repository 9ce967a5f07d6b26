"""Partial data said out loud: a run cut short (as a kill leaves it) or a factor level never run is named in
derive, the terminal, HTML and LaTeX, and a threshold that needs a missing cell is "not determined", not a number.

The runs are real (labrun on the simulated rig); a kill is reproduced by cutting the journal to its first N
trial_end events, trials.csv to the same trials and the manifest back to `running`, which is what a crash
after trial N leaves on disk (docs/contracts.md §4.3).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from tests.conftest import REPO, labrun


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """One whole pull_cone run (48 trials, blocked by inclination 50°, 60°, 70°) and one grip_state run."""
    out = tmp_path_factory.mktemp("whole")
    exe = str(Path(sys.executable).with_name("labrun"))
    procs = {p: subprocess.Popen([exe, str(REPO / "protocols" / f"{p}.yaml"), "--yes", "--seed", "1", "--out",
                                  str(out)], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for p in ("pull_cone", "grip_state")}
    found = {}
    for name, proc in procs.items():
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err[-2000:]
        (found[name],) = [p for p in (out / name).iterdir() if (p / "manifest.json").exists()]
    return found


def cut(run: Path, dest: Path, n_ends: int) -> tuple[Path, list[int]]:
    """A copy of `run` as a crash after its n-th finished trial leaves it; returns it and the trials kept."""
    copy = dest / run.parent.name / run.name
    shutil.copytree(run, copy)
    kept_lines, done = [], []
    for line in (copy / "journal.jsonl").read_text().splitlines(keepends=True):
        if len(done) >= n_ends:
            break
        kept_lines.append(line)
        event = json.loads(line)
        if event["event"] == "trial_end":
            done.append(event["trial"])
    (copy / "journal.jsonl").write_text("".join(kept_lines))
    df = pd.read_csv(copy / "trials.csv")
    df[df["trial"].isin(done)].to_csv(copy / "trials.csv", index=False)
    manifest = json.loads((copy / "manifest.json").read_text())
    (copy / "manifest.json").write_text(json.dumps({**manifest, "status": "running", "end": None}))
    return copy, done


def _levels_run(run: Path) -> set[float]:
    return set(pd.read_csv(run / "trials.csv")["surface_incline_deg"].astype(float))


def test_a_whole_run_is_not_called_incomplete(runs):
    r = labrun("derive", str(runs["pull_cone"]), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["incomplete"] == [] and d["not_determined"] == {} and d["theta_s_min_deg"] == 60
    assert "INCOMPLETE" not in r.stderr


def test_a_run_killed_at_trial_20_is_incomplete_and_theta_s_min_not_determined(runs, tmp_path):
    run, done = cut(runs["pull_cone"], tmp_path, 20)
    assert 70.0 not in _levels_run(run)                # blocked order: 70° comes last and was never reached
    r = labrun("derive", str(run), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["theta_s_min_deg"] is None
    why = d["not_determined"]["theta_s_min_deg"]
    assert "not determined" in why and "θ_s = 70°, θ_p = 0°" in why
    assert any("20 of 48 designed trials finished" in line and "labrun resume" in line for line in d["incomplete"])
    assert any("surface_incline_deg level(s) 70 " in line for line in d["incomplete"])
    assert d["F_p_min_N"] is not None                   # what needs no Table I cell is still derived
    text = labrun("derive", str(run))
    assert text.returncode == 0
    line = next(ln for ln in text.stdout.splitlines() if ln.startswith("theta_s_min_deg"))
    assert "not determined" in line and "60 " not in line.split("(published")[0]
    assert text.stdout.splitlines()[0].startswith("WARNING: INCOMPLETE RUN")


def test_the_report_names_the_incomplete_run_in_terminal_html_and_latex(runs, tmp_path):
    run, _ = cut(runs["pull_cone"], tmp_path / "cut", 20)
    out = tmp_path / "rep"
    r = labrun("report", str(run), "--out", str(out), "--format", "html,tex")
    assert r.returncode == 0, r.stderr
    assert "warning: INCOMPLETE RUN pull_cone/" in r.stderr and "20 of 48" in r.stderr
    html = (out / "report.html").read_text(encoding="utf-8")
    assert 'id="banner-incomplete"' in html and "20 of 48 designed trials finished" in html
    assert "no data problems" not in html
    card = html[html.index('id="th-theta_s_min_deg"'):]
    card = card[:card.index("</dl>")]
    import re

    (value,) = re.findall(r'<div class="value[^"]*">([^<]*)</div>', card)
    assert value == "not determined"
    thresholds = (out / "tables" / "thresholds.tex").read_text(encoding="ascii")
    row = next(ln for ln in thresholds.splitlines() if ln.startswith("$\\theta_\\mathrm{s,min}$"))
    assert "not determined" in row
    doc = (out / "latex" / "report.tex").read_text(encoding="ascii")
    assert "INCOMPLETE" in doc and "20 of 48 designed trials finished" in doc
    table_i = (out / "tables" / "table_i.tex").read_text(encoding="ascii")
    assert "NOT RUN" in table_i                        # the table's own note names the cells never run


def test_a_run_with_every_level_but_not_every_repetition_keeps_its_threshold(runs, tmp_path):
    """Killed in the last block: 70° has some trials at every pull angle. The run is incomplete (said), but no
    designed cell is empty, so θ_s,min is determined from the cells that are there."""
    df = pd.read_csv(runs["pull_cone"] / "trials.csv")
    order = [json.loads(ln)["trial"] for ln in (runs["pull_cone"] / "journal.jsonl").read_text().splitlines()
             if '"trial_end"' in ln]
    by_trial = df.set_index("trial")
    seen: set[tuple] = set()
    n = 0
    while len(seen) < 12:                          # the first point at which every cell has a trial
        t = order[n]
        seen.add((by_trial.at[t, "surface_incline_deg"], by_trial.at[t, "pull_angle_deg"]))
        n += 1
    assert n < 48
    run, _ = cut(runs["pull_cone"], tmp_path, n)
    d = json.loads(labrun("derive", str(run), "--json").stdout)
    assert d["theta_s_min_deg"] is not None and "theta_s_min_deg" not in d["not_determined"]
    assert any(f"{n} of 48 designed trials finished" in line for line in d["incomplete"])


def test_a_grip_state_case_never_run_leaves_w_th_not_determined(runs, tmp_path):
    src = runs["grip_state"]
    order = [json.loads(ln) for ln in (src / "journal.jsonl").read_text().splitlines()]
    cases = [e["row"]["case"] for e in order if e["event"] == "trial_end"]
    first_of_last = cases.index(cases[-1])            # blocked by case: the last block is one case
    run, _ = cut(src, tmp_path, first_of_last)
    d = json.loads(labrun("derive", str(run), "--json").stdout)
    last = cases[-1]
    name = "W_th_grasp" if last.startswith("grasp") else "W_th_release"
    other = "W_th_release" if name == "W_th_grasp" else "W_th_grasp"
    assert d[name] is None and last in d["not_determined"][name]
    assert d[other] is not None and other not in d["not_determined"]


def test_a_journal_cut_below_its_table_is_named(runs, tmp_path):
    """The journal is the record: trials.csv rows it does not record are reported, not passed over."""
    run = tmp_path / "pull_cone" / runs["pull_cone"].name
    shutil.copytree(runs["pull_cone"], run)
    lines = (run / "journal.jsonl").read_text().splitlines(keepends=True)
    (run / "journal.jsonl").write_text("".join(lines[:10]))
    r = labrun("derive", str(run), "--json")
    assert r.returncode == 0, r.stderr
    assert "trials.csv holds" in r.stderr and "journal.jsonl does not record" in r.stderr
