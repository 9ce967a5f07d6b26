"""Pooling said out loud: sources apart unless --pool, the same simulated data twice flagged, exclusions honoured."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from suregrip.analysis.analyse import analyse, derive_json
from suregrip.errors import InputError
from suregrip.store.marks import add_exclusion
from suregrip.store.reading import load_runs
from tests.conftest import REPO, labrun

PAPER_I = REPO / "results" / "paper" / "table_i"


def _copy(tmp: Path, name: str, simulated: bool, seed: int = 1, rig: str = "sim", forces=None) -> Path:
    """A pull_cone run made of the published Table I means (four trials per cell), as measured or simulated."""
    run = tmp / "pull_cone" / name
    run.mkdir(parents=True)
    m = json.loads((PAPER_I / "manifest.json").read_text())
    m.update(source="measured", simulated=simulated, seed=seed, rig={"name": rig, "text": f"name: {rig}\n"},
             printed=None)
    m["protocol"] = {**m["protocol"], "sha256": "ab" * 32}
    (run / "manifest.json").write_text(json.dumps(m))
    one = pd.read_csv(PAPER_I / "trials.csv")
    rows = pd.concat([one.assign(rep=k) for k in range(1, 5)], ignore_index=True)
    rows["trial"] = range(1, len(rows) + 1)
    if forces is not None:
        rows["peak_force_N"] = forces(rows)
    rows.to_csv(run / "trials.csv", index=False)
    return run


def test_sources_are_apart_unless_pooled(tmp_path):
    sim = _copy(tmp_path, "sim", simulated=True)
    real = _copy(tmp_path, "real", simulated=False, rig="bench-mark10")
    runs = load_runs([sim, real])
    with pytest.raises(InputError, match="different sources.*simulated: 1.*--pool|different sources.*--pool"):
        analyse(runs)
    pooled = analyse(runs, pool=True)
    assert any("POOLED" in line for line in pooled.pooling)
    assert int(pooled.tables["table_i"].frame["n"].iloc[0]) == 8
    r = labrun("derive", str(sim), str(real))
    assert r.returncode == 2 and "--pool" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    out = tmp_path / "rep"
    r = labrun("report", str(sim), str(real), "--out", str(out), "--format", "html")
    assert r.returncode == 0, r.stderr
    for kind in ("measured", "simulated"):
        html = (out / kind / "report.html").read_text()
        assert html.count('<code title="') >= 1
    assert "SIMULATED" in (out / "simulated" / "report.html").read_text()
    assert 'id="banner-simulated"' not in (out / "measured" / "report.html").read_text()


def test_a_peer_rig_is_its_own_source(tmp_path):
    peer = _copy(tmp_path, "peer", simulated=False, rig="bench-mark10")
    m = json.loads((peer / "manifest.json").read_text())
    m["rig"]["text"] = "name: bench-mark10\ngauge:\n  driver: mark10\n  port: /tmp/suregrip/mark10\n"
    (peer / "manifest.json").write_text(json.dumps(m))
    real = _copy(tmp_path, "real", simulated=False, rig="bench-mark10")
    (run_peer, run_real) = load_runs([peer, real])
    assert (run_peer.kind, run_real.kind) == ("peer", "measured")
    # the catalogue reads the same rig text the same way (its SQL uses the store's pattern)
    rows = json.loads(labrun("runs", str(tmp_path), "--json").stdout)
    assert {r["run"]: r["source"] for r in rows} == {"pull_cone/peer": "peer", "pull_cone/real": "measured"}
    with pytest.raises(InputError, match="peer: 1"):
        analyse([run_peer, run_real])


def test_identical_simulated_runs_are_flagged(tmp_path):
    a = _copy(tmp_path, "a", simulated=True, seed=7)
    b = _copy(tmp_path, "b", simulated=True, seed=7)
    c = _copy(tmp_path, "c", simulated=True, seed=8)
    res = analyse(load_runs([a, b, c]))
    (line,) = [x for x in res.pooling if "SAME DATA" in x]
    assert "seed 7" in line and "pull_cone/a" in line and "pull_cone/b" in line and "pull_cone/c" not in line
    html_path = tmp_path / "r"
    r = labrun("report", str(a), str(b), "--out", str(html_path), "--format", "html")
    assert r.returncode == 0 and 'id="banner-pooling"' in (html_path / "report.html").read_text()
    assert "SAME DATA" in r.stderr


def test_excluded_trials_and_runs_are_left_out_and_listed(tmp_path):
    # one wild trial in the 50°/0° cell: excluding it brings that cell back to the published mean
    def wild(rows):
        f = rows["peak_force_N"].copy()
        f[(rows["surface_incline_deg"] == 50) & (rows["pull_angle_deg"] == 0) & (rows["rep"] == 2)] = 500.0
        return f
    run = _copy(tmp_path, "wild", simulated=False, forces=wild)
    trials = pd.read_csv(run / "trials.csv")
    bad = int(trials.loc[trials["peak_force_N"] == 500.0, "trial"].iloc[0])
    before = analyse(load_runs([run])).tables["table_i"].frame
    assert before.loc[(before["θ_s [°]"] == 50) & (before["θ_p [°]"] == 0), "F_p mean [N]"].iloc[0] > 100
    add_exclusion(run, "gauge slipped off the hook", trial=bad)
    res = analyse(load_runs([run]))
    t = res.tables["table_i"].frame
    cell = t[(t["θ_s [°]"] == 50) & (t["θ_p [°]"] == 0)].iloc[0]
    assert cell["F_p mean [N]"] == pytest.approx(5.35) and cell["n"] == 3
    assert res.excluded == [f"{run}: trial {bad} excluded (gauge slipped off the hook)"]
    r = labrun("report", str(run), "--out", str(tmp_path / "rep"), "--format", "html")
    assert r.returncode == 0, r.stderr
    assert "gauge slipped off the hook" in (tmp_path / "rep" / "report.html").read_text()
    # the whole run, from the journal or from the command line
    other = _copy(tmp_path, "other", simulated=False, forces=lambda rows: rows["peak_force_N"] * 2)
    both = json.loads(labrun("derive", str(run), str(other), "--json", "--exclude", str(other)).stdout)
    alone = derive_json(analyse(load_runs([run])))
    assert both == alone
    add_exclusion(other, "wrong cone mounted")
    res = analyse(load_runs([run, other]))
    assert [str(r.path) for r in res.runs] == [str(run)] and "wrong cone mounted" in res.excluded[0]
    r = labrun("derive", str(run), "--exclude", str(tmp_path / "nope"))
    assert r.returncode == 2 and "--exclude" in r.stderr
    shutil.rmtree(other)
