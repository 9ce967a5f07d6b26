"""labrun runs: the DuckDB catalogue lists every run folder with what it holds; --sql joins manifests and trials."""

from __future__ import annotations

import json

import pytest

from benchmarks.run_folders import make_run_folders
from suregrip.errors import InputError
from suregrip.store.catalogue import list_runs, open_catalogue, query
from suregrip.store.marks import add_exclusion, add_note
from tests.conftest import REPO, labrun


@pytest.fixture(scope="module")
def thousand(tmp_path_factory):
    root = tmp_path_factory.mktemp("catalogue")
    return root, make_run_folders(root, 1000)


def test_lists_every_one_of_a_thousand_runs(thousand):
    root, truth = thousand
    r = labrun("runs", str(root), "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)
    assert len(rows) == 1000
    got = {row["run"]: row for row in rows}
    for t in truth:
        row = got[t["run"]]
        for k in ("protocol", "operator", "rig", "source", "status", "trials_ok", "trials_failed", "notes", "start"):
            assert row[k] == t[k], (t["run"], k)


def test_filters(thousand):
    root, truth = thousand
    cat = open_catalogue([root])
    try:
        rows = list_runs(cat, protocol="grip_state", operator="ben", status="complete")
        want = {t["run"] for t in truth if (t["protocol"], t["operator"], t["status"]) == ("grip_state", "ben",
                                                                                          "complete")}
        assert {r["run"] for r in rows} == want and want
        rows = list_runs(cat, since="2026-12-20", rig="sim")
        assert {r["run"] for r in rows} == {t["run"] for t in truth if t["start"] >= "2026-12-20" and t["rig"] == "sim"}
        assert [r["start"] for r in rows] == sorted((r["start"] for r in rows), reverse=True)
        with pytest.raises(InputError, match="YYYY-MM-DD"):
            list_runs(cat, since="yesterday")
    finally:
        cat.close()


def test_sql_joins_manifests_and_trials(thousand):
    root, truth = thousand
    r = labrun("runs", str(root), "--json", "--sql",
               "SELECT json_extract_string(m.manifest, '$.operator') AS operator, count(*) AS n, "
               "sum(TRY_CAST(t.peak_force_N AS DOUBLE)) AS total_N FROM manifests m JOIN trials t USING (run) "
               "WHERE t.status = 'ok' GROUP BY 1 ORDER BY 1")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)
    for row in rows:
        mine = [t for t in truth if t["operator"] == row["operator"]]
        ok = [f for t in mine for f in t["forces"][t["trials_failed"]:]]
        assert row["n"] == len(ok) and row["total_N"] == pytest.approx(sum(ok))
    assert [row["operator"] for row in rows] == ["ada", "ben", "chen"]


def test_notes_exclusions_and_samples_on_real_runs(tmp_path):
    import shutil

    run = tmp_path / "finger_combinations" / "run"
    shutil.copytree(REPO / "results" / "paper" / "table_ii", run)
    add_note(run, "a <b>bold</b> note", trial=2)
    add_exclusion(run, "gauge slipped", trial=3)
    add_exclusion(run, "", trial=4, include=True)
    with pytest.raises(InputError, match="no trial 99"):
        add_exclusion(run, "x", trial=99)
    with pytest.raises(InputError, match="reason"):
        add_exclusion(run, " ", trial=1)
    cat = open_catalogue([tmp_path], with_samples=True)
    try:
        (row,) = list_runs(cat)
        assert row["trials_excluded"] == 1 and row["notes"] == "trial 2: a <b>bold</b> note"
        assert query(cat, "SELECT count(*) AS n FROM samples")[0]["n"] == 0
    finally:
        cat.close()
    r = labrun("runs", str(tmp_path), "--sql", "SELECT nonsense FROM nowhere")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    r = labrun("runs", str(tmp_path / "missing"))
    assert r.returncode == 2 and "no such folder" in r.stderr


def test_a_damaged_manifest_or_journal_line_hides_no_other_run(tmp_path):
    truth = make_run_folders(tmp_path, 6)
    bad = tmp_path / truth[1]["run"]
    (bad / "manifest.json").write_bytes(b'{"protocol": {"na\xff')                    # torn and not UTF-8
    with open(tmp_path / truth[2]["run"] / "journal.jsonl", "ab") as fh:
        fh.write(b'[1, 2]\n{"event": "note", "trial": "x", "text": "kept", "time": 3}\n\xfe\n')
    cat = open_catalogue([tmp_path])
    try:
        rows = {r["run"]: r for r in list_runs(cat)}
        assert set(rows) == {t["run"] for t in truth}
        damaged = rows[truth[1]["run"]]
        # nothing says where its data came from: not listed as measured
        assert damaged["status"] == "manifest unreadable" and damaged["source"] == "unknown"
        assert damaged["trials_ok"] == truth[1]["trials_ok"]
        assert "kept" in rows[truth[2]["run"]]["notes"]
        for t in truth[2:]:
            assert rows[t["run"]]["operator"] == t["operator"] and rows[t["run"]]["trials_failed"] == t["trials_failed"]
    finally:
        cat.close()


def test_the_command_line_filters_as_the_api_does(thousand):
    root, truth = thousand
    r = labrun("runs", str(root), "--protocol", "pull_cone", "--since=2026-12-25", "--json")
    assert r.returncode == 0, r.stderr
    want = {t["run"] for t in truth if t["protocol"] == "pull_cone" and t["start"] >= "2026-12-25"}
    assert {row["run"] for row in json.loads(r.stdout)} == want and want
    r = labrun("runs", str(root), "--bogus")
    assert r.returncode == 2 and r.stderr.strip().splitlines() == ["labrun: error: No such option: --bogus "
                                                                   "(see labrun --help)"]
    r = labrun("runs", str(root), "--since", "yesterday")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "YYYY-MM-DD" in r.stderr


@pytest.mark.parametrize("columns", [60, 80, 160])
def test_run_ids_never_wrap_in_the_table(tmp_path, columns):
    """The run id is what resume, note and exclude take: each appears whole on one line at any width (the other
    columns fold, or are left out with a note when even folded they do not fit)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    truth = make_run_folders(tmp_path, 6)
    add_note(tmp_path / truth[0]["run"], "a long note about the gauge that was re-zeroed twice before trial 3 " * 3)
    exe = Path(sys.executable).with_name("labrun")
    r = subprocess.run([str(exe), "runs", str(tmp_path)], capture_output=True, text=True, cwd=REPO, timeout=120,
                       env=dict(os.environ, COLUMNS=str(columns)))
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert max(len(line) for line in lines) <= columns
    for t in truth:
        assert sum(t["run"] in line for line in lines) == 1, (t["run"], r.stdout)


@pytest.mark.parametrize("flag, value", [("--status", "bogus"), ("--source", "fake")])
def test_unknown_status_or_source_is_refused(tmp_path, flag, value):
    make_run_folders(tmp_path, 2)
    r = labrun("runs", str(tmp_path), flag, value)
    assert r.returncode == 2 and r.stdout == ""
    (line,) = r.stderr.strip().splitlines()
    assert value in line and ("complete, aborted" in line if flag == "--status" else "measured, peer" in line)


def test_the_table_shows_a_notes_text_as_it_is(tmp_path):
    """Brackets are not rich markup ('[N]' and '[x]' were eaten) and an escape code does not reach the terminal."""
    import shutil

    run = tmp_path / "finger_combinations" / "run"
    shutil.copytree(REPO / "results" / "paper" / "table_ii", run)
    add_note(run, "force [N] too high [x] \x1b[31mred\x1b[0m")
    r = labrun("runs", str(tmp_path), "--sql", "SELECT notes FROM runs")    # one column: the note unfolded
    assert r.returncode == 0, r.stderr
    assert "force [N] too high [x] \ufffd[31mred\ufffd[0m" in r.stdout
    assert "\x1b" not in r.stdout
