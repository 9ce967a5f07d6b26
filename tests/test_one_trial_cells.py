"""A cell of one trial has no standard deviation: every table that prints 'mean ± SD (n)' shows it as
'mean (1)', never '± 0.00' (the run's console summary, the report's HTML and LaTeX)."""

from __future__ import annotations

import pandas as pd

from suregrip.analysis.model import TableResult
from suregrip.analysis.summary import run_summary
from suregrip.report.html import table_view
from suregrip.report.tex import table_tex


def _pull_trials() -> pd.DataFrame:
    # θ_s 50 / θ_p 0 has one ok trial (its twin failed), θ_s 50 / θ_p 30 two
    return pd.DataFrame({
        "trial": [1, 2, 3, 4], "rep": [1, 2, 1, 2], "status": ["ok", "failed", "ok", "ok"], "error": ["", "x", "", ""],
        "surface": "cone", "surface_incline_deg": [50, 50, 50, 50], "pull_angle_deg": [0, 0, 30, 30],
        "fingers": "1-10", "n_f": 10, "n_u": 5, "peak_force_N": [14.0, None, 10.0, 12.0]})


def test_the_run_summary_gives_one_trial_no_sd():
    _, table = run_summary("pull", _pull_trials())
    row = table.iloc[0]
    assert row["θ_p = 0°"] == "14.00 (1)"
    assert row["θ_p = 30°"] == "11.00 ± 1.41 (2)"


def _table_i(sd_of_one: float) -> TableResult:
    frame = pd.DataFrame({"θ_s [°]": [50, 50], "θ_p [°]": [0, 30], "F_p mean [N]": [14.0, 11.0],
                          "F_p SD [N]": [sd_of_one, 1.41421], "n": [1, 2]})
    return TableResult("table_i", "Table I", frame)


def test_the_report_gives_one_trial_no_sd_in_html_and_latex():
    for sd in (float("nan"), 0.0):                 # absent, or a 0 that some frame holds for it
        t = _table_i(sd)
        cells = [c for row in table_view(t).rows for c in row]
        assert "14.00 (1)" in cells and "11.00 ± 1.41 (2)" in cells
        assert not any("± 0.00" in c for c in cells)
        tex = table_tex(t)
        assert "14.00 (1)" in tex and "\\pm" in tex          # the n = 2 cell keeps its SD
        assert "14.00 \\ensuremath{\\pm}" not in tex
