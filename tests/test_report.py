"""Reports: HTML (escaped, self-contained, inline SVG figures), PDF, LaTeX tables, comparison, bad data.

The analysis layer's output is built here by hand from real run folders (labrun on the simulated rig)
and from the papers' published values, in the shape `suregrip.analysis.model` fixes.
"""

from __future__ import annotations

import copy
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from suregrip.analysis.model import AnalysisResult, RunData, TableResult, Threshold
from suregrip.errors import InputError
from suregrip.report.html import compare_table, key_columns, numeric, render_html
from suregrip.report.tex import latex_escape, tabular, write_tex_tables
from suregrip.report.writer import write_report
from tests.conftest import REPO, SEVEN_PROTOCOL_RUNS

# the session fixtures below read the seven protocols' runs (conftest): one worker builds them once
pytestmark = pytest.mark.xdist_group(SEVEN_PROTOCOL_RUNS)

PROTOCOLS = ("pull_cone", "finger_combinations", "detect_localize", "slope_cone60", "evaluate_samples", "grip_state")
XSS = "<script>alert(1)</script>"
TABLE_I_PUBLISHED = {  # paper 000, Table I: mean F_p [N] by θ_s (rows) and θ_p (columns)
    50: (5.35, 7.83, 8.40, 10.73), 60: (11.75, 15.15, 23.20, 17.75), 70: (20.75, 24.10, 33.13, 47.78)}
TABLE_II_PUBLISHED = [  # finger set, n_f, n_u, GR, F_p
    ("2,3,4", 3, 3, 0.3, 6.43), ("1,2,5,6", 4, 3, 0.4, 8.10), ("2,3,4,5", 4, 4, 0.4, 9.75),
    ("6-10", 5, 0, 0.5, 5.58), ("1,2,4,5,6", 5, 4, 0.5, 11.35), ("1-5", 5, 5, 0.5, 11.40),
    ("1,6,7,8,9,10", 6, 1, 0.6, 5.90), ("1,2,4,5,6,10", 6, 4, 0.6, 10.73), ("1,5,6,7,8,9,10", 7, 2, 0.7, 8.48),
    ("1,2,5,6,7,8,9,10", 8, 3, 0.8, 9.20), ("1-10", 10, 5, 1.0, 11.75)]


# -- building AnalysisResults by hand ------------------------------------------------------------------------------

def _ok(df: pd.DataFrame) -> pd.DataFrame:
    return df[df["status"] == "ok"] if "status" in df.columns else df


def table_i(df: pd.DataFrame) -> pd.DataFrame:
    g = _ok(df).groupby(["surface_incline_deg", "pull_angle_deg"])["peak_force_N"].mean().unstack()
    g.columns = [f"F_p at θ_p = {int(c)}° [N]" for c in g.columns]
    return g.reset_index().rename(columns={"surface_incline_deg": "θ_s [°]"})


def table_ii(df: pd.DataFrame) -> pd.DataFrame:
    g = _ok(df).groupby("fingers", sort=False).agg(n_f=("n_f", "first"), n_u=("n_u", "first"),
                                                    F=("peak_force_N", "mean"), sd=("peak_force_N", "std"),
                                                    n=("peak_force_N", "count")).reset_index()
    g = g.sort_values(["n_f", "n_u"], kind="stable").reset_index(drop=True)
    return pd.DataFrame({"Finger combination": g["fingers"], "n_f": g["n_f"], "n_u": g["n_u"],
                         "GR": g["n_f"] / 10.0, "F_p [N]": g["F"], "SD [N]": g["sd"], "n": g["n"]})


def table_iii(df: pd.DataFrame) -> pd.DataFrame:
    g = _ok(df).groupby("handhold")[["x_mm", "y_mm", "z_mm", "gt_x_mm", "gt_y_mm", "gt_z_mm"]].mean().reset_index()
    calc = g[["x_mm", "y_mm", "z_mm"]].to_numpy()
    true = g[["gt_x_mm", "gt_y_mm", "gt_z_mm"]].to_numpy()
    return pd.DataFrame({
        "Handhold": g["handhold"], "X [mm]": g["x_mm"], "Y [mm]": g["y_mm"], "Z [mm]": g["z_mm"],
        "X_W [mm]": g["gt_x_mm"], "Y_W [mm]": g["gt_y_mm"], "Z_W [mm]": g["gt_z_mm"],
        "Calc. dist. [mm]": np.linalg.norm(calc, axis=1), "True dist. [mm]": np.linalg.norm(true, axis=1),
        "Range error [mm]": np.linalg.norm(calc, axis=1) - np.linalg.norm(true, axis=1),
        "3-D error [mm]": np.linalg.norm(calc - true, axis=1)})


def table_iv(df: pd.DataFrame) -> pd.DataFrame:
    g = _ok(df).groupby(["plane", "side"])[["u_mm", "v_mm", "slope_deg", "cad_u_mm", "cad_v_mm",
                                             "true_slope_deg"]].mean().reset_index()
    return pd.DataFrame({
        "Plane": g["plane"], "Side": g["side"], "u [mm]": g["u_mm"], "v [mm]": g["v_mm"],
        "CAD u [mm]": g["cad_u_mm"], "CAD v [mm]": g["cad_v_mm"], "θ_s [°]": g["slope_deg"],
        "True slope [°]": g["true_slope_deg"],
        "Pos. error [mm]": np.hypot(g["u_mm"] - g["cad_u_mm"], g["v_mm"] - g["cad_v_mm"]),
        "Slope error [°]": g["slope_deg"] - g["true_slope_deg"]})


def samples_table(df: pd.DataFrame) -> pd.DataFrame:
    g = _ok(df).groupby("sample", sort=False).agg(GR=("GR", "mean"), f_u=("f_u", "mean"),
                                                   suitable=("suitable", "all"),
                                                   F=("peak_force_N", "mean")).reset_index()
    return g.rename(columns={"sample": "Sample", "suitable": "Suitable", "F": "F_p at 0° [N]"})


def grip_table(df: pd.DataFrame) -> pd.DataFrame:
    return _ok(df).groupby(["case", "gripper"]).agg(W_min=("W_min", "min"), W_max=("W_max", "max"),
                                                     n=("trial", "count")).reset_index()


TITLES = {"table_i": "Table I: average pulling force F_p at different surface inclinations θ_s",
          "table_ii": "Table II: average pulling force F_p for finger combinations",
          "table_iii": "Table III: calculated against measured handhold positions",
          "table_iv": "Table IV: slope calculation results",
          "samples": "Algorithm evaluation (Fig. 8): GR, f_u and pull force per sample",
          "grip_state": "Grip state: W_n extremes per case"}


def load_run(path: Path) -> RunData:
    m = json.loads((path / "manifest.json").read_text())
    df = pd.read_csv(path / "trials.csv")
    return RunData(path=path, manifest=m, trials=df, procedure=m["procedure"], protocol=m["protocol"]["name"],
                   simulated=bool(m["simulated"]), source=m["source"],
                   n_failed=int((df["status"] != "ok").sum()), samples_dir=path / "samples")


def thresholds(values: dict[str, float | None] | None = None) -> dict[str, Threshold]:
    v = {"F_p_min_N": 2.97, "target_force_N": 11.88, "theta_s_min_deg": 60.0, "theta_s_min_theory_deg": 59.0,
         "GR_min": 0.4, "f_u_min": 2.0, "W_th_grasp": 0.74, "W_th_release": 0.84, **(values or {})}
    return {
        "F_p_min_N": Threshold("F_p_min_N", v["F_p_min_N"], "robot weight under lunar gravity shared by the "
                               "supporting limbs: m g / n", {"robot_mass_kg": 5.5, "gravity_m_s2": 1.62,
                                                             "supporting_limbs": 3}, published=3.0),
        "target_force_N": Threshold("target_force_N", v["target_force_N"], "F_p,min times the safety factor",
                                    {"safety_factor": 4.0}, published=11.75),
        "theta_s_min_deg": Threshold("theta_s_min_deg", v["theta_s_min_deg"],
                                     "smallest inclination whose weakest pull angle holds at least F*",
                                     {"pull_angle_deg": 0}, margin=3.9, sf_range=(2.0, 3.9), published=60.0),
        "theta_s_min_theory_deg": Threshold("theta_s_min_theory_deg", v["theta_s_min_theory_deg"],
                                            "α + atan(1/μ_s), eq. (4) read as a minimum",
                                            {"alpha_deg": 18.0, "mu_s": 1.15}),
        "GR_min": Threshold("GR_min", v["GR_min"], "smallest GR whose sets all hold F_p,min", published=0.4),
        "f_u_min": Threshold("f_u_min", v["f_u_min"], "smallest f_u whose sets all hold F_p,min", published=2.0),
        "W_th_grasp": Threshold("W_th_grasp", v["W_th_grasp"], "midpoint of the gap between failed maxima and "
                                "successful minima, gripper closed", interval=(0.58, 0.89), margin=0.155,
                                published=0.89),
        "W_th_release": Threshold("W_th_release", v["W_th_release"], "midpoint of the gap, gripper open",
                                  interval=(0.76, 0.91), margin=0.075, note="the sets nearly touch",
                                  published=0.91),
    }


def result_from(runs: list[RunData], messages: list[str] | None = None) -> AnalysisResult:
    """What the analysis would hand over for these runs (tables named for people, thresholds with rules)."""
    tables: dict[str, TableResult] = {}

    def add(key: str, frame: pd.DataFrame, rs: list[RunData], notes: list[str] | None = None) -> None:
        tables[key] = TableResult(key, TITLES[key], frame, notes or [], [r.path for r in rs])

    by = {r.protocol: r for r in runs}
    if "pull_cone" in by:
        add("table_i", table_i(by["pull_cone"].trials), [by["pull_cone"]])
    if "finger_combinations" in by:
        add("table_ii", table_ii(by["finger_combinations"].trials), [by["finger_combinations"]],
            ["GR here is the share of fingers mounted (Table II); in perception it is the share that qualify."])
    if "detect_localize" in by:
        add("table_iii", table_iii(by["detect_localize"].trials), [by["detect_localize"]],
            ["The paper prints a difference of ranges as the error; both measures are given."])
    if "slope_cone60" in by:
        add("table_iv", table_iv(by["slope_cone60"].trials), [by["slope_cone60"]])
    if "evaluate_samples" in by:
        add("samples", samples_table(by["evaluate_samples"].trials), [by["evaluate_samples"]])
    if "grip_state" in by:
        add("grip_state", grip_table(by["grip_state"].trials), [by["grip_state"]])
    return AnalysisResult(runs=runs, tables=tables, thresholds=thresholds(), messages=messages or [])


def published_result(root: Path) -> AnalysisResult:
    """The papers' values as a result of 'published' runs (results/paper/ style)."""
    rows = [{"trial": i + 1, "rep": 1, "status": "ok", "error": None, "surface": "cone", "surface_incline_deg": s,
             "pull_angle_deg": a, "fingers": "1-10", "n_f": 10, "n_u": 5, "peak_force_N": f}
            for i, (s, a, f) in enumerate((s, a, f) for s, fs in TABLE_I_PUBLISHED.items()
                                          for a, f in zip((0, 30, 60, 90), fs, strict=True))]
    fc = [{"trial": i + 1, "rep": 1, "status": "ok", "error": None, "surface": "cone", "surface_incline_deg": 60,
           "pull_angle_deg": 0, "fingers": f, "n_f": nf, "n_u": nu, "peak_force_N": fp}
          for i, (f, nf, nu, _gr, fp) in enumerate(TABLE_II_PUBLISHED)]
    runs = []
    for name, trials in (("pull_cone", pd.DataFrame(rows)), ("finger_combinations", pd.DataFrame(fc))):
        path = root / "paper" / name / "published"
        path.mkdir(parents=True, exist_ok=True)
        manifest = {"protocol": {"name": name, "sha256": "0" * 64, "title": f"{name} (published)"},
                    "rig": {"name": "paper"}, "software": {"version": "0.1.0", "git_commit": None},
                    "operator": "Panorel, Goh, Nagaoka", "source": "published", "simulated": False,
                    "procedure": "pull", "status": "complete"}
        runs.append(RunData(path, manifest, trials, "pull", name, False, "published"))
    res = result_from(runs)
    res.tables["table_ii"].frame["GR"] = [r[3] for r in TABLE_II_PUBLISHED]
    res.thresholds = thresholds({"F_p_min_N": 3.0, "target_force_N": 11.75, "W_th_grasp": 0.89,
                                 "W_th_release": 0.91, "theta_s_min_theory_deg": None})
    return res


# -- fixtures: real run folders (conftest's protocol_runs), one report written once ---------------------------------

@pytest.fixture(scope="session")
def sim_result(protocol_runs) -> AnalysisResult:
    runs = [load_run(protocol_runs[p]) for p in PROTOCOLS]
    runs[0].manifest = {**runs[0].manifest, "operator": XSS}
    return result_from(runs, messages=["pull_cone: 1 trial with status failed left out of Table I",
                                       "a note with <b>markup</b> & an ampersand"])


@pytest.fixture(scope="session")
def paper_result(tmp_path_factory) -> AnalysisResult:
    return published_result(tmp_path_factory.mktemp("paper"))


@pytest.fixture(scope="session")
def report(sim_result, paper_result, tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("report")
    return write_report(sim_result, out, compare=paper_result)


@pytest.fixture(scope="session")
def html(report) -> str:
    return report["html"].read_text(encoding="utf-8")


# -- HTML ----------------------------------------------------------------------------------------------------------

def test_write_report_writes_every_format(report, tmp_path):
    assert report["html"].name == "report.html" and report["html"].stat().st_size > 10_000
    assert report["pdf"].name == "report.pdf" and report["pdf"].read_bytes()[:5] == b"%PDF-"
    names = sorted(p.name for p in report["tex"])
    assert names == sorted(["grip_state.tex", "samples.tex", "table_i.tex", "table_ii.tex", "table_iii.tex",
                            "table_iv.tex", "thresholds.tex"])
    assert all(p.parent.name == "tables" for p in report["tex"])
    with pytest.raises(InputError, match="docx"):
        write_report(AnalysisResult([], {}, {}), tmp_path / "x", formats={"html", "docx"})


def test_html_autoescapes_manifest_and_messages(html):
    assert XSS not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert "<b>markup</b>" not in html and "&lt;b&gt;markup&lt;/b&gt; &amp; an ampersand" in html
    assert "<script" not in html.lower()          # the report carries no script at all


def test_html_is_self_contained_with_inline_svg_figures(html):
    assert not re.search(r"""(?:src|href|xlink:href)\s*=\s*["']?\s*(?:https?:)?//""", html, re.I)
    assert not re.search(r"""url\(\s*["']?\s*(?:https?:)?//""", html, re.I)
    assert "<link" not in html and "@import" not in html and "<img" not in html
    svgs = re.findall(r'<svg class="figure-svg"[^>]*aria-label="([^"]+)"', html)
    assert {"fig-table-i", "fig-table-ii", "fig-table-iii", "fig-table-iv", "fig-grip-state"} <= set(svgs)
    assert len([s for s in svgs if s.startswith("fig-detect-")]) == 3       # detect, slope and evaluate runs
    ids = re.findall(r'\bid="([^"]+)"', html)
    assert len(ids) == len(set(ids)), "ids of the inline figures collide"
    refs = set(re.findall(r'(?:href="#|url\(#)([^")]+)', html))
    assert refs <= set(ids)
    assert "numbers are the ids of trials.csv" in html                      # drawn from the stored handholds


def test_html_banners(html, sim_result, paper_result, tmp_path):
    assert 'id="banner-simulated"' in html and ">SIMULATED<" in html
    assert 'id="banner-published"' not in html
    pub = render_html(paper_result)
    assert 'id="banner-published"' in pub and ">PUBLISHED<" in pub and 'id="banner-simulated"' not in pub
    measured = copy.copy(sim_result)
    measured.runs = [copy.copy(r) for r in sim_result.runs[:1]]
    measured.runs[0].simulated = False
    plain = render_html(measured)
    assert 'id="banner-simulated"' not in plain and 'id="banner-published"' not in plain


def test_html_shows_tables_thresholds_provenance(html, sim_result, protocol_runs):
    t1 = sim_result.tables["table_i"].frame
    assert f"{t1.iloc[0, 1]:.2f}" in html
    for name in ("F_p_min_N", "theta_s_min_deg", "W_th_grasp", "W_th_release", "GR_min", "f_u_min"):
        assert f'id="th-{name}"' in html
    assert "smallest inclination whose weakest pull angle holds at least F*" in html
    assert "[0.58, 0.89]" in html and "2 – 3.90" in html                 # interval and SF range
    manifest = json.loads((protocol_runs["pull_cone"] / "manifest.json").read_text())
    assert manifest["protocol"]["sha256"][:12] in html
    assert manifest["software"]["git_commit"][:10] in html
    assert "+dirty" in html or manifest["software"]["git_dirty"] is False
    assert manifest["start"] in html
    assert "pull_cone: 1 trial with status failed left out of Table I" in html


def test_compare_shows_differences(html, sim_result):
    section = html[html.index('<section id="comparison">'):html.index('<section id="provenance"')]
    t1 = sim_result.tables["table_i"].frame
    new = float(t1.loc[t1["θ_s [°]"] == 50, "F_p at θ_p = 0° [N]"].iloc[0])
    assert "was 5.35" in section
    assert f"Δ {new - 5.35:+.2f}".replace("-", "−") in section
    assert "was 11.75" in section and "was 6.43" in section                 # Table I 60/0 and Table II FC1
    th = section[section.index("compare-thresholds"):]
    assert "2.97" in th and ">3<" in th and "−0.03" in th                  # F_p,min new, published, Δ
    assert "Only in this report" in section                                 # tables the paper result lacks


def test_compare_alignment_on_key_columns():
    a = pd.DataFrame({"θ_s [°]": [50.0, 60.0, 70.0], "F [N]": [5.4, 12.0, 21.0], "n": [4, 4, 4]})
    b = pd.DataFrame({"θ_s [°]": [70, 60], "F [N]": [20.75, 11.75], "n": [1, 1]})
    assert key_columns(a, b) == ["θ_s [°]"]
    ct = compare_table("t", TableResult("t", "T", a), TableResult("t", "T", b))
    assert ct.aligned and ct.keys == ["θ_s [°]"]
    rows = {r[0].new: r for r in ct.rows}
    assert rows["50"][1].flag == "new" and rows["50"][1].old is None
    assert rows["60"][1].old == "11.75" and rows["60"][1].delta == "+0.25 (+2.1 %)"
    assert rows["70"][2].delta is None and rows["70"][2].flag == "count"    # n is shown, not compared
    long_a = pd.DataFrame({"Plane": [1, 1, 2], "Side": ["L", "R", "L"], "slope": [61.0, 59.0, 60.0]})
    long_b = pd.DataFrame({"Plane": [1, 1, 2], "Side": ["L", "R", "R"], "slope": [68.5, 53.0, 56.8]})
    ct = compare_table("iv", TableResult("iv", "IV", long_a), TableResult("iv", "IV", long_b))
    assert ct.keys == ["Plane", "Side"] and [c.flag for c in ct.rows[-1]][:2] == ["gone", "gone"]
    wide = pd.DataFrame({"x": [1.5, 2.5], "y": [1.0, 2.0]})                  # no key-like leading column
    ct = compare_table("w", TableResult("w", "W", wide), TableResult("w", "W", wide))
    assert not ct.aligned and "no key columns" in ct.note
    assert numeric("11.75 ± 0.80 (4)") == 11.75 and numeric("±1.87") == 1.87 and numeric("2,3,4") is None


def test_empty_result_and_bad_data_do_not_crash(tmp_path):
    empty = AnalysisResult(
        runs=[], messages=["no run folder had trials for Table I"],
        tables={"table_i": TableResult("table_i", "Table I", pd.DataFrame(columns=["θ_s [°]", "F_p [N]"])),
                "table_iii": TableResult("table_iii", "Table III", pd.DataFrame())},
        thresholds={"theta_s_min_deg": Threshold("theta_s_min_deg", None, "needs Table I")})
    out = write_report(empty, tmp_path / "r", compare=empty)
    text = out["html"].read_text()
    assert "no run folder had trials for Table I" in text and "No data for this table." in text
    assert "figure left out" in text and "not derived" in text and "<svg" not in text
    assert out["pdf"].stat().st_size > 1000
    for p in out["tex"]:
        assert p.read_text().count("\\begin{tabular}") == p.read_text().count("\\end{tabular}") == 1


def test_missing_samples_leave_the_figure_out(sim_result, protocol_runs, tmp_path):
    grip = copy.copy(next(r for r in sim_result.runs if r.procedure == "grip_state"))
    shutil.copytree(grip.path, tmp_path / "g")
    for p in (tmp_path / "g" / "samples").iterdir():
        p.unlink()
    grip.path, grip.samples_dir = tmp_path / "g", tmp_path / "g" / "samples"
    res = AnalysisResult([grip], {}, thresholds(), [])
    text = render_html(res)
    assert "No grip-state samples" in text and "fig-grip-state" not in text


# -- PDF -----------------------------------------------------------------------------------------------------------

def _pdftotext(path: Path) -> str:
    exe = shutil.which("pdftotext")
    if exe is None:
        pytest.skip("pdftotext not installed (apt-get install poppler-utils)")
    r = subprocess.run([exe, "-layout", str(path), "-"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_pdf_shows_table_numbers(report, sim_result):
    text = _pdftotext(report["pdf"])
    assert "SIMULATED" in text
    t1 = sim_result.tables["table_i"].frame
    for v in t1.iloc[:, 1:].to_numpy().ravel():
        assert f"{v:.2f}" in text
    t3 = sim_result.tables["table_iii"].frame
    assert f"{t3['3-D error [mm]'].iloc[0]:.2f}" in text
    assert "θ_s,min" in text and "Provenance" in text and "was 5.35" in text


# -- LaTeX ---------------------------------------------------------------------------------------------------------

def test_latex_escape_specials():
    assert latex_escape("a & b % $ # _ { } ~ ^ \\") == (
        r"a \& b \% \$ \# \_ \{ \} \textasciitilde{} \textasciicircum{} \textbackslash{}")
    assert latex_escape("θ_s = 60° ± 2") == r"\ensuremath{\theta}\_s = 60\ensuremath{^\circ} \ensuremath{\pm} 2"
    assert latex_escape("μ_s σ² −1 <x>") == (
        r"\ensuremath{\mu}\_s \ensuremath{\sigma}\ensuremath{^2} \ensuremath{-}1 \textless{}x\textgreater{}")
    assert latex_escape("naïve 漢").isascii()


def _cells(line: str) -> int:
    return len(re.split(r"(?<!\\)&", line))


def test_tex_tables_are_balanced_booktabs(report):
    for p in report["tex"]:
        text = p.read_text(encoding="ascii")
        assert text.count("\\begin{tabular}") == text.count("\\end{tabular}") == 1
        assert text.count("\\toprule") == text.count("\\midrule") == text.count("\\bottomrule") == 1
        spec = re.search(r"\\begin\{tabular\}\{([lr]+)\}", text).group(1)
        body = text[text.index("\\toprule"):text.index("\\bottomrule")]
        rows = [ln for ln in body.splitlines() if ln.endswith("\\\\")]
        assert rows and all(_cells(r) == len(spec) for r in rows), p.name
        assert "°" not in text and "θ" not in text


def test_tex_compiles_with_pdflatex(report, tmp_path):
    exe = shutil.which("pdflatex")
    if exe is None:
        pytest.skip("pdflatex not installed (apt-get install texlive-latex-base texlive-latex-recommended)")
    special = TableResult("special", "specials", pd.DataFrame({
        "name & # _ {x} ~ ^ \\ %": ["a_b & c", "50% of $5 #1 ~x^2 {y} \\z"], "θ_s [°]": [60.0, 70.0],
        "±": ["±1.87", "μ_s ≥ 1"]}))
    extra = write_tex_tables(AnalysisResult([], {"special": special}, {}), tmp_path / "extra")
    inputs = "\n".join(f"\\begin{{table}}[h]\\centering\\input{{{p.as_posix()}}}\\end{{table}}\\clearpage"
                       for p in [*report["tex"], *extra])
    doc = tmp_path / "doc.tex"
    doc.write_text("\\documentclass{article}\n\\usepackage[margin=5mm,landscape]{geometry}\n\\usepackage{booktabs}\n"
                   "\\begin{document}\n\\tiny\n" + inputs + "\n\\end{document}\n")
    r = subprocess.run([exe, "-interaction=nonstopmode", "-halt-on-error", doc.name], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-3000:]
    assert (tmp_path / "doc.pdf").stat().st_size > 1000


def test_tabular_of_an_empty_frame():
    assert "no data" in tabular(pd.DataFrame(columns=["a", "b"]))
    assert "no data" in tabular(pd.DataFrame())


# -- headless Chromium ---------------------------------------------------------------------------------------------

PROBE = """<script>
(function () {
  var errors = [];
  window.addEventListener("error", function (e) {
    var t = e.target;
    errors.push(t && t !== window && t.tagName ? "resource " + t.tagName + " " + (t.src || t.href || "")
                                               : "js " + e.message);
  }, true);
  window.addEventListener("load", function () {
    var all = document.querySelectorAll("*"), external = [], dupes = {}, ids = {};
    for (var i = 0; i < all.length; i++) {
      var el = all[i];
      for (var j = 0; j < el.attributes.length; j++) {
        var a = el.attributes[j];
        if (/(^|:)(src|href|srcset|poster|data|action)$/i.test(a.name) && !/^\\s*(#|data:)/i.test(a.value)) {
          external.push(el.tagName + " " + a.name + "=" + a.value);
        }
        if (/url\\(\\s*["']?\\s*(?!#|data:)/i.test(a.value) && a.name !== "title") {
          external.push(el.tagName + " " + a.value);
        }
      }
      if (el.id) { if (ids[el.id]) dupes[el.id] = 1; ids[el.id] = 1; }
    }
    var imgs = Array.prototype.slice.call(document.images);
    var uses = Array.prototype.slice.call(document.querySelectorAll("use"));
    var clips = Array.prototype.slice.call(document.querySelectorAll("[clip-path]"));
    var figs = Array.prototype.slice.call(document.querySelectorAll("svg.figure-svg"));
    var imagesInSvg = Array.prototype.slice.call(document.querySelectorAll("svg image"));
    var ref = function (v) { var m = /#([^")]+)/.exec(v || ""); return m && document.getElementById(m[1]); };
    var big = function (r) { return r.width > 50 && r.height > 50; };
    var some = function (r) { return r.width > 0 && r.height > 0; };
    var href = function (u) { return u.getAttribute("href") || u.getAttribute("xlink:href"); };
    var report = {
      errors: errors,
      external: external,
      badImages: imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); }).length,
      svgFigures: figs.length,
      emptyFigures: figs.filter(function (s) { return !big(s.getBoundingClientRect()); }).length,
      svgImages: imagesInSvg.length,
      badSvgImages: imagesInSvg.filter(function (i) { return !some(i.getBBox()); }).length,
      unresolvedUse: uses.filter(function (u) { return !ref(href(u)); }).length,
      unresolvedClip: clips.filter(function (c) { return !ref(c.getAttribute("clip-path")); }).length,
      duplicateIds: Object.keys(dupes).length,
      textLength: document.body.innerText.length,
      overflowX: document.documentElement.scrollWidth > window.innerWidth + 1
    };
    document.documentElement.setAttribute("data-probe", JSON.stringify(report));
  });
})();
</script>"""


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    pytest.skip("chromium not installed (apt-get install chromium)")


def _chromium_run(exe: str, url: str, profile: Path, *extra: str) -> subprocess.CompletedProcess:
    args = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--disable-default-apps", "--host-resolver-rules=MAP * ~NOTFOUND", f"--user-data-dir={profile}",
            "--enable-logging=stderr", "--v=0", "--window-size=1280,2000", *extra, url]
    return subprocess.run(args, capture_output=True, text=True, timeout=120)


def test_chromium_loads_the_report_without_errors(report, tmp_path):
    exe = _chromium()
    text = report["html"].read_text(encoding="utf-8")
    assert "<head>" in text
    probe = report["html"].with_name("probe.html")          # beside the report: same file:// origin and folder
    probe.write_text(text.replace("<head>", "<head>" + PROBE, 1), encoding="utf-8")
    try:
        r = _chromium_run(exe, probe.as_uri(), tmp_path / "profile", "--dump-dom")
    finally:
        probe.unlink()
    assert r.returncode == 0, r.stderr[-3000:]
    m = re.search(r'data-probe="([^"]*)"', r.stdout)
    assert m, "the page's load event never ran: " + r.stderr[-2000:]
    import html as htmllib

    probe_data = json.loads(htmllib.unescape(m.group(1)))
    console = [ln for ln in r.stderr.splitlines() if ":CONSOLE" in ln or "Uncaught" in ln]
    assert console == [], console
    assert probe_data["errors"] == [] and probe_data["external"] == []
    assert probe_data["badImages"] == 0 and probe_data["emptyFigures"] == 0
    assert probe_data["svgFigures"] == 10 and probe_data["svgImages"] >= 5 and probe_data["badSvgImages"] == 0
    assert probe_data["unresolvedUse"] == 0 and probe_data["unresolvedClip"] == 0
    assert probe_data["duplicateIds"] == 0 and probe_data["textLength"] > 2000
    assert not probe_data["overflowX"], "the page scrolls sideways at 1280 px"
    shot = tmp_path / "shot.png"
    r = _chromium_run(exe, report["html"].as_uri(), tmp_path / "profile2", f"--screenshot={shot}",
                      "--hide-scrollbars")
    assert r.returncode == 0 and shot.stat().st_size > 20_000, r.stderr[-2000:]
    console = [ln for ln in r.stderr.splitlines() if ":CONSOLE" in ln]
    assert console == [], console


def test_a_figure_that_cannot_be_drawn_leaves_a_note(sim_result, tmp_path):
    det = copy.copy(next(r for r in sim_result.runs if r.procedure == "detect"))
    shutil.copytree(det.path, tmp_path / "d")
    for p in (tmp_path / "d" / "samples").glob("*depth00.npy"):
        p.write_bytes(b"not a numpy file")
    det.path, det.samples_dir = tmp_path / "d", tmp_path / "d" / "samples"
    text = render_html(AnalysisResult([det], {}, {}, []))
    assert "Figure could not be drawn" in text and "fig-detect-1" not in text


def test_pdf_fetches_nothing(tmp_path):
    import http.server
    import threading

    hits: list[str] = []

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 - the http.server API
            hits.append(self.path)
            self.send_response(404)
            self.end_headers()

        def log_message(self, *args):
            pass

    server = http.server.HTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        url = f"http://127.0.0.1:{server.server_port}"
        from suregrip.report.pdf import write_pdf

        out = write_pdf(f'<html><head><link rel="stylesheet" href="{url}/a.css"></head><body><p>x</p>'
                        f'<img src="{url}/b.png"><img src="file:///etc/hostname"></body></html>', tmp_path / "x.pdf")
    finally:
        server.shutdown()
    assert out.stat().st_size > 500 and hits == []


# -- one report of every protocol kind, analysed for real, beside the papers' values ---------------------------------

@pytest.fixture(scope="session")
def full_report(protocol_runs, tmp_path_factory):
    """The runs found in the seven protocols' results folder (as `labrun report results/` finds them), analysed
    for real and reported beside the papers' published values, analysed the same way."""
    from suregrip.analysis.analyse import analyse
    from suregrip.store.reading import load_runs

    results = next(iter(protocol_runs.values())).parent.parent
    result = analyse(load_runs([results]))
    assert sorted(r.path for r in result.runs) == sorted(protocol_runs.values())    # the seven runs, no other
    published = analyse(load_runs([REPO / "results" / "paper"]))
    out = tmp_path_factory.mktemp("full")
    return result, write_report(result, out, compare=published), out


def test_with_the_analysis_layer(full_report):
    """`labrun report results/` of simulated runs: banner, figures, the comparison, every format."""
    _, out, _ = full_report
    text = out["html"].read_text()
    assert 'id="banner-simulated"' in text and "Figure could not be drawn" not in text
    assert len(re.findall(r'<svg class="figure-svg"', text)) >= 6
    assert "was " in text[text.index('<section id="comparison">'):]
    assert out["pdf"].stat().st_size > 10_000 and all(p.is_file() for p in out["tex"])


def test_one_report_holds_every_kind_and_the_comparison(full_report):
    result, written, out = full_report
    assert set(result.tables) == {"table_i", "table_ii", "table_iii", "table_iv", "samples", "grip_state", "map"}
    html = written["html"].read_text(encoding="utf-8")
    for key in result.tables:
        assert f'<section id="{key}"' in html
    assert "fig-map-1" in html and 'data-compare="table_ii"' in html and "Rows aligned on <code>Fingers</code>" in html
    # Table III's overlay numbers are Table III's ids: every stored detection of the detect run names one
    stored = sorted((result.tables["table_iii"].runs[0] / "samples").glob("*.handholds.json"))
    ids = {h["table_id"] for p in stored for h in json.loads(p.read_text())["handholds"]}
    assert ids - {None} <= {int(h) for h in result.tables["table_iii"].frame["Handhold"] if str(h).isdigit()}
    assert ids - {None}


def test_every_figure_is_an_svg_and_a_pdf(full_report):
    _, written, out = full_report
    files = written["figures"]
    stems = {p.stem for p in files}
    assert {"table_i", "table_ii", "table_iii", "table_iv", "grip_state", "map", "force_table_i",
            "force_table_ii"} <= stems
    for stem in stems:
        svg, pdf = out / "figures" / f"{stem}.svg", out / "figures" / f"{stem}.pdf"
        assert svg.read_text(encoding="utf-8").lstrip().startswith(("<?xml", "<svg")), stem
        assert pdf.read_bytes()[:5] == b"%PDF-", stem
    html = written["html"].read_text(encoding="utf-8")
    cells = {s for s in stems if s.startswith(("force_table_i-", "force_table_ii-"))}   # files only, one per cell
    assert html.count('<svg class="figure-svg"') == len(stems - cells)
    frame = full_report[0].tables["table_i"].frame
    want = {f"force_table_i-{a:g}-{b:g}" for a, b in zip(frame["θ_s [°]"], frame["θ_p [°]"], strict=True)}
    assert {s for s in cells if s.startswith("force_table_i-")} == want and len(want) == 12
    assert len({s for s in cells if s.startswith("force_table_ii-")}) == len(full_report[0].tables["table_ii"].frame)
    assert "<code>figures/force_table_i-60-30.svg</code>" in html


def test_the_page_shows_the_figure_files_drawings(full_report):
    """Each figure in the page is its figures/<id>.svg: the same paths (text drawn as paths), not another drawing."""
    _, written, out = full_report
    html = written["html"].read_text(encoding="utf-8")
    shown = dict(re.findall(r'<figure id="figure-([^"]+)">\s*(<svg class="figure-svg".*?</svg>)', html, flags=re.S))
    assert len(shown) == html.count('<svg class="figure-svg"') >= 8
    path_data = re.compile(r'\sd="([^"]+)"')
    for ident, svg in shown.items():
        drawing = (out / "figures" / f"{ident}.svg").read_text(encoding="utf-8")
        assert path_data.findall(svg) == path_data.findall(drawing) != [], ident


def test_table_i_tex_is_the_three_by_four_matrix(full_report):
    result, _, out = full_report
    text = (out / "tables" / "table_i.tex").read_text(encoding="ascii")
    body = text[text.index("\\midrule"):text.index("\\bottomrule")]
    rows = [ln for ln in body.splitlines() if ln.endswith("\\\\")]
    assert len(rows) == 3 and all(_cells(r) == 5 for r in rows)
    head = text[text.index("\\toprule"):text.index("\\midrule")]
    assert "$\\theta_\\mathrm{s}$" in head and "$\\theta_\\mathrm{p} = 90^\\circ$" in head
    long = result.tables["table_i"].frame
    cell = long[(long["θ_s [°]"] == 60) & (long["θ_p [°]"] == 30)].iloc[0]
    row60 = next(r for r in rows if r.startswith("60 &"))
    assert f"{cell['F_p mean [N]']:.2f} \\ensuremath{{\\pm}} {cell['F_p SD [N]']:.2f} ({int(cell['n'])})" in row60
    th = (out / "tables" / "thresholds.tex").read_text(encoding="ascii")
    assert "$W_\\mathrm{th}^\\mathrm{grasp}$" in th and "$\\theta_\\mathrm{s,min}$" in th and " 60 " in th


def test_report_tex_compiles_and_the_pdfs_render(full_report, tmp_path):
    _, written, out = full_report
    exe = shutil.which("pdflatex")
    if exe is None:
        pytest.skip("pdflatex not installed (apt-get install texlive-latex-base texlive-latex-recommended)")
    doc = written["report_tex"].read_text(encoding="ascii")
    assert doc.count("\\input{../tables/") >= 9 and doc.count("\\includegraphics") >= 8
    r = subprocess.run([exe, "-interaction=nonstopmode", "-halt-on-error", "report.tex"], cwd=out / "latex",
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stdout[-3000:]
    ppm = shutil.which("pdftoppm")
    if ppm is None:
        pytest.skip("pdftoppm not installed (apt-get install poppler-utils)")
    assert (out / "latex" / "report.pdf").is_file()                    # the LaTeX PDF lands in latex/, not beside
    assert written["pdf"] == out / "report.pdf"                        # the seven-kind report's weasyprint PDF
    for pdf in (out / "latex" / "report.pdf", written["pdf"]):
        r = subprocess.run([ppm, "-r", "30", "-png", str(pdf), str(tmp_path / pdf.stem)], capture_output=True,
                           text=True, timeout=180)
        assert r.returncode == 0, r.stderr
        assert len(list(tmp_path.glob(f"{pdf.stem}-*.png"))) >= 3
        for png in tmp_path.glob("*.png"):
            png.unlink()


def test_chromium_renders_the_full_report(full_report, tmp_path):
    exe = _chromium()
    _, written, _ = full_report
    text = written["html"].read_text(encoding="utf-8")
    probe = written["html"].with_name("probe.html")
    probe.write_text(text.replace("<head>", "<head>" + PROBE, 1), encoding="utf-8")
    try:
        r = _chromium_run(exe, probe.as_uri(), tmp_path / "profile", "--dump-dom")
    finally:
        probe.unlink()
    assert r.returncode == 0, r.stderr[-3000:]
    import html as htmllib

    data = json.loads(htmllib.unescape(re.search(r'data-probe="([^"]*)"', r.stdout).group(1)))
    assert data["errors"] == [] and data["external"] == [] and data["emptyFigures"] == 0
    assert data["svgFigures"] >= 10 and data["duplicateIds"] == 0 and data["unresolvedUse"] == 0


def test_control_characters_from_the_run_files_are_shown_as_replacement_characters(protocol_runs, tmp_path):
    """A damaged factor value and an escape code pasted into a note reach neither the page (HTML forbids them)
    nor the figures (no font draws them: matplotlib warned "Glyph 27 missing"); each shows as U+FFFD."""
    from tests.conftest import labrun

    run = tmp_path / "pull_cone"
    shutil.copytree(protocol_runs["pull_cone"], run)
    trials = run / "trials.csv"
    lines = trials.read_text().splitlines(keepends=True)
    assert ",1-10," in lines[1]
    lines[1] = lines[1].replace(",1-10,", ",1-\x1b10,", 1)
    trials.write_text("".join(lines))
    assert labrun("note", str(run), "tip \x1b[31mred\x1b[0m").returncode == 0
    r = labrun("report", str(run), "--out", str(tmp_path / "rep"), "--format", "html")
    assert r.returncode == 0, r.stderr
    assert "Glyph" not in r.stderr, r.stderr
    html = (tmp_path / "rep" / "report.html").read_text(encoding="utf-8")
    assert not re.search(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]", html)
    assert "1-\ufffd10" in html and "tip \ufffd[31mred\ufffd[0m" in html
