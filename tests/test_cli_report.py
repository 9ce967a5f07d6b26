"""`labrun derive` and `labrun report` as an operator runs them."""

from __future__ import annotations

import json

from tests.conftest import REPO, labrun


def test_derive_json_on_the_papers_values():
    r = labrun("derive", str(REPO / "results" / "paper"), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert set(d) == {"F_p_min_N", "target_force_N", "safety_factor", "theta_s_min_deg", "theta_s_min_theory_deg",
                      "GR_min", "f_u_min", "W_th_grasp", "W_th_grasp_interval", "W_th_release",
                      "W_th_release_interval", "not_determined", "incomplete"}
    assert d["not_determined"] == {} and d["incomplete"] == []          # the paper's tables are whole
    assert d["theta_s_min_deg"] == 60 and d["GR_min"] == 0.4 and d["f_u_min"] == 2
    assert 0.58 < d["W_th_grasp"] < 0.89 and 0.76 < d["W_th_release"] < 0.91
    # a larger safety factor asks more of the cone: the 60° cone's weakest pull no longer suffices
    r = labrun("derive", str(REPO / "results" / "paper"), "--json", "--safety-factor", "4.5")
    assert json.loads(r.stdout)["theta_s_min_deg"] == 70


def test_report_writes_the_formats_asked_for(tmp_path):
    out = tmp_path / "rep"
    r = labrun("report", str(REPO / "results" / "paper"), "--out", str(out), "--format", "html,tex")
    assert r.returncode == 0, r.stderr
    assert (out / "report.html").exists() and not (out / "report.pdf").exists()
    assert list((out / "tables").glob("*.tex"))
    assert "PUBLISHED" in (out / "report.html").read_text()


def test_report_bad_input_is_one_line(tmp_path):
    for args in (["report", str(tmp_path / "nothing-here")], ["report", str(REPO / "results" / "paper"), "--format",
                                                                  "docx"], ["derive", str(tmp_path)]):
        r = labrun(*args)
        assert r.returncode == 2, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
