"""The comparison joins each table on its key columns: a dropped or reordered finger set still meets its own row."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from suregrip.analysis.analyse import analyse
from suregrip.analysis.model import TableResult
from suregrip.report.compare import compare_table, delta
from suregrip.store.reading import load_runs
from tests.conftest import REPO

PAPER = REPO / "results" / "paper"


def _measured_copy(tmp_path: Path, name: str, edit) -> Path:
    """A measured run folder made from the papers' Table II rows, edited (rows dropped, reordered, changed)."""
    run = tmp_path / name / "run"
    run.mkdir(parents=True)
    manifest = json.loads((PAPER / "table_ii" / "manifest.json").read_text())
    manifest.update(source="measured", simulated=False, printed=None)
    (run / "manifest.json").write_text(json.dumps(manifest))
    trials = pd.read_csv(PAPER / "table_ii" / "trials.csv", dtype={"fingers": str})
    edit(trials).to_csv(run / "trials.csv", index=False)
    return run


def _published_force() -> dict[str, float]:
    df = pd.read_csv(PAPER / "table_ii" / "trials.csv", dtype={"fingers": str})
    return dict(zip(df["fingers"], df["peak_force_N"], strict=True))


def _pairs(tmp_path: Path, name: str, edit) -> tuple[dict[str, tuple[str, str | None]], object]:
    new = analyse(load_runs([_measured_copy(tmp_path, name, edit)])).tables["table_ii"]
    old = analyse(load_runs([PAPER / "table_ii"])).tables["table_ii"]
    ct = compare_table("table_ii", new, old)
    assert ct.aligned and ct.keys == ["Fingers"]
    col = ct.columns.index("F_p mean [N]") + len(ct.keys)
    return {r[0].new: (r[col].new, r[col].old) for r in ct.rows}, ct


@pytest.mark.parametrize("name,edit", [
    ("dropped", lambda d: d[d["fingers"] != "2,3,4"].assign(peak_force_N=lambda x: x["peak_force_N"] + 1.0)),
    ("reordered", lambda d: d.iloc[::-1].assign(trial=range(1, len(d) + 1), peak_force_N=lambda x: x["peak_force_N"]
                                                 * 1.5)),
])
def test_table_ii_pairs_each_finger_set_with_its_published_row(tmp_path, name, edit):
    published = _published_force()
    pairs, ct = _pairs(tmp_path, name, edit)
    shift = (lambda f: f + 1.0) if name == "dropped" else (lambda f: f * 1.5)
    for fingers, (new, old) in pairs.items():
        if name == "dropped" and fingers == "2,3,4":
            assert new == "–" and old == f"{published[fingers]:.2f}"       # the published row with no partner
            continue
        assert old == f"{published[fingers]:.2f}", fingers
        assert new == f"{shift(published[fingers]):.2f}", fingers
    assert set(pairs) == set(published)
    assert ct.n_only_old == (1 if name == "dropped" else 0) and ct.n_only_new == 0


def test_n_is_shown_not_compared_and_near_zero_is_absolute():
    a = pd.DataFrame({"Case": ["x", "y", "z"], "W": [0.45, 12.0, 21.0], "n": [4, 4, 4], "GT": [1.0, 2.0, 3.0]})
    b = pd.DataFrame({"Case": ["z", "y", "w"], "W": [20.0, 0.02, 5.0], "n": [1, 1, 1], "GT": [3.0, 2.5, 1.0]})
    ct = compare_table("t", TableResult("t", "T", a, keys=["Case"], measured=["W"]),
                       TableResult("t", "T", b, keys=["Case"]))
    rows = {r[0].new: r for r in ct.rows}
    w, n, gt = (ct.columns.index(c) + 1 for c in ("W", "n", "GT"))
    assert rows["x"][0].flag == "new" and rows["x"][w].old is None
    assert rows["z"][w].delta == "+1.00 (+5.0 %)" and rows["z"][w].flag == "changed"
    assert rows["y"][w].delta == "+11.98" and "%" not in rows["y"][w].delta      # reference near zero: absolute
    assert rows["y"][w].flag == "big"
    assert all(r[n].flag in ("count", "new", "gone") and r[n].delta is None for r in ct.rows)
    assert rows["y"][gt].flag == "differs" and rows["y"][gt].delta is None          # descriptive: not a difference
    assert rows["z"][gt].flag == ""
    assert [c.flag for c in ct.rows[-1]][:1] == ["gone"] and ct.rows[-1][0].new == "w"
    assert ct.n_changed == 2


def test_relative_only_away_from_zero():
    assert delta(2.0, 1.0) == ("+1.00 (+100 %)", "big")
    assert delta(0.45, 0.02, scale=20.0) == ("+0.43", "changed")
    assert delta(1.0, 0.0) == ("+1.00", "changed")          # no scale to judge a change from exactly zero
    assert delta(None, 1.0) == (None, "gone")


def test_the_published_thresholds_are_on_the_w_th_cards(tmp_path):
    from suregrip.report.html import render_html

    res = analyse(load_runs([PAPER / "grip_state"]))
    th = res.thresholds["W_th_grasp"]
    assert th.published == pytest.approx((0.58 + 0.89) / 2) and "0.58" in th.published_note
    html = render_html(res)
    card = html[html.index('id="th-W_th_grasp"'):]
    card = card[:card.index("</dl>")]
    assert "published</dt><dd>0.73" in card.replace("\n", "") or "published</dt><dd>0.74" in card.replace("\n", "")
    assert "[0.58, 0.89]" in card


def test_a_table_that_cannot_be_joined_says_so():
    a = pd.DataFrame({"Fingers": ["1", "1"], "F": [1.0, 2.0]})
    b = pd.DataFrame({"Fingers": ["1"], "F": [1.0]})
    ct = compare_table("t", TableResult("t", "T", a, keys=["Fingers"]), TableResult("t", "T", b))
    assert not ct.aligned and "a key repeats" in ct.note


def test_dropping_the_published_folder_leaves_table_ii_alone(tmp_path):
    shutil.copytree(PAPER / "table_ii", tmp_path / "p")
    res = analyse(load_runs([tmp_path / "p"]))
    assert res.tables["table_ii"].keys == ["Fingers"]
