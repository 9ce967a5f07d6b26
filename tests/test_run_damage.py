"""Damaged run files: resume either refuses with one line naming the file, or continues without
running a finished trial again. Mutations: truncation, corrupt bytes, wrong types, deleted keys, deleted files."""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path

import pytest
from hypothesis import event, example, given, settings
from hypothesis import strategies as st
from rich.console import Console

from suregrip.errors import SureGripError
from suregrip.protocol.loading import load_protocol, load_rig
from suregrip.runner.resume import resume_run
from suregrip.runner.run import RunOptions, start_run
from suregrip.store.run_folder import RunFolder
from tests.conftest import REPO

TINY = """\
name: tiny
title: Four pulls
procedure:
  kind: pull
fixed:
  surface: cone
  surface_incline_deg: 60
  fingers: "1-10"
factors:
  pull_angle_deg: [0, 30]
repetitions: 2
"""


def quiet() -> Console:
    return Console(file=io.StringIO(), width=120)


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory) -> Path:
    """A four-trial run on the simulated rig whose journal ends after trial 2, as a crash leaves it."""
    folder = tmp_path_factory.mktemp("template")
    (folder / "tiny.yaml").write_text(TINY)
    result = start_run(load_protocol(folder / "tiny.yaml"), load_rig(REPO / "rigs" / "sim.yaml"), folder / "out",
                       seed=1, options=RunOptions(assume_yes=True, console=quiet()))
    run = result.folder.path
    lines = (run / "journal.jsonl").read_text().splitlines(keepends=True)
    third = next(i for i, line in enumerate(lines) if '"trial_start"' in line and '"trial": 3' in line)
    (run / "journal.jsonl").write_text("".join(lines[:third]))
    m = json.loads((run / "manifest.json").read_text())
    (run / "manifest.json").write_text(json.dumps({**m, "status": "running", "end": None}, indent=1))
    return run


def _finished(journal: Path) -> set[int]:
    """Trials whose ok/failed trial_end is still readable in a (possibly damaged) journal."""
    try:
        return set(RunFolder(journal.parent).finished_rows_all(lenient=True))
    except SureGripError:
        return set()


_files = st.sampled_from(["journal.jsonl", "manifest.json"])
_edits = st.one_of(
    st.tuples(st.just("truncate"), _files, st.floats(0.0, 1.0)),
    st.tuples(st.just("bytes"), _files, st.floats(0.0, 1.0), st.binary(min_size=1, max_size=8)),
    st.tuples(st.just("delete_file"), _files),
    st.tuples(st.just("line_type"), st.integers(0, 12), st.sampled_from(["[]", "7", "null", '"x"', "{}"])),
    st.tuples(st.just("field"), st.integers(0, 12), st.sampled_from(["trial", "row", "rows", "event"]),
              st.sampled_from([None, "3", [], {}, 1.5, True, -1])),
    st.tuples(st.just("manifest_key"), st.sampled_from(["protocol", "rig", "seed", "status"]),
              st.sampled_from([None, "x", 7, [], {}, "DELETE"])),
)


def _apply(run: Path, edit: tuple) -> None:
    kind = edit[0]
    if kind in ("truncate", "bytes", "delete_file"):
        p = run / edit[1]
        if not p.exists():
            return
        if kind == "delete_file":
            p.unlink()
            return
        data = p.read_bytes()
        at = int(edit[2] * len(data))
        p.write_bytes(data[:at] if kind == "truncate" else data[:at] + edit[3] + data[at + len(edit[3]):])
    elif kind in ("line_type", "field"):
        p = run / "journal.jsonl"
        if not p.exists():
            return
        lines = p.read_bytes().split(b"\n")
        i = edit[1] % max(len(lines), 1)
        if kind == "line_type":
            lines[i] = edit[2].encode()
        else:
            try:
                event = json.loads(lines[i])
            except ValueError:
                return
            if isinstance(event, dict):
                event[edit[2]] = edit[3]
                lines[i] = json.dumps(event).encode()
        p.write_bytes(b"\n".join(lines))
    elif kind == "manifest_key":
        p = run / "manifest.json"
        try:
            m = json.loads(p.read_text())
        except (ValueError, UnicodeDecodeError, FileNotFoundError):
            return
        if not isinstance(m, dict):
            return
        if edit[2] == "DELETE":
            m.pop(edit[1], None)
        else:
            m[edit[1]] = edit[2]
        p.write_text(json.dumps(m))


@settings(max_examples=60, derandomize=True)
@given(edits=st.lists(_edits, min_size=1, max_size=3), force=st.booleans())
def test_damaged_run_files_never_give_a_traceback_nor_a_trial_twice(interrupted, tmp_path_factory, edits, force):
    run = tmp_path_factory.mktemp("damaged") / interrupted.name
    shutil.copytree(interrupted, run)
    for edit in edits:
        _apply(run, edit)
    before = _finished(run / "journal.jsonl")
    try:
        resume_run(run, RunOptions(assume_yes=True, console=quiet()), force=force)
    except SureGripError as exc:
        assert "\n" not in str(exc) and str(exc)
        event("refused with one line")
        return
    event("resumed")
    events = list(RunFolder(run).events(lenient=True))
    resumed = [e for e in events if e.get("event") == "resume"]
    assert resumed, "a resume that ran must say so in the journal"
    after_resume = events[events.index(resumed[-1]):]
    again = {e["trial"] for e in after_resume if e.get("event") == "trial_start"} & before
    assert not again, f"finished trials {sorted(again)} ran again after {edits}"


def test_an_append_after_a_torn_line_cuts_it_and_keeps_every_whole_event(tmp_path):
    folder = RunFolder(tmp_path)
    folder.append("run_start", seed=1)
    with open(tmp_path / "journal.jsonl", "ab") as fh:
        fh.write(b'{"event": "trial_end", "trial": 1, "ro')          # killed mid-line
    folder.append("resume", pid=7)
    events = list(folder.events())                                   # strict: no damaged line left
    assert [e["event"] for e in events] == ["run_start", "resume"] and events[1]["pid"] == 7


def test_a_full_disk_stops_the_run_with_one_line_and_resume_finishes_it(tmp_path):
    """RLIMIT_FSIZE (prlimit --fsize) makes a write past 10 kB fail as a full disk does (EFBIG; Python ignores
    SIGXFSZ). The run stops with one line saying how to go on; resume then runs each missing trial once."""
    import os
    import stat
    import subprocess
    import sys

    exe = Path(sys.executable).with_name("labrun")
    out = tmp_path / "out"
    done = subprocess.run(["prlimit", "--fsize=10000", str(exe), str(REPO / "protocols" / "pull_cone.yaml"), "--yes",
                           "--seed", "3", "--out", str(out)], capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, COLUMNS="160"))
    run = next(out.glob("*/*/manifest.json")).parent
    last = done.stderr.strip().splitlines()[-1]
    assert done.returncode == 2 and last == (f"labrun: error: {run}: cannot write the run (File too large); every "
                                             f"trial recorded before this is kept: free space or fix permissions, "
                                             f"then labrun resume {run}"), done.stderr[-2000:]
    kept = set(RunFolder(run).finished_rows_all())
    assert 0 < len(kept) < 48
    (run / ".tmp-trials.csv.x1y2").write_text("left by a kill")
    from tests.conftest import labrun

    r = labrun("resume", str(run), "--yes")
    assert r.returncode == 0, r.stderr[-2000:]
    events = list(RunFolder(run).events())
    resumed_at = next(i for i, e in enumerate(events) if e["event"] == "resume")
    again = {e["trial"] for e in events[resumed_at:] if e["event"] == "trial_start"}
    assert not kept & again and kept | again == set(range(1, 49))      # each missing trial once, no finished one
    assert not list(run.glob(".tmp-*"))                                   # the kill's leftovers are gone
    old = os.umask(0o022)
    os.umask(old)
    for name in ("manifest.json", "trials.csv", "journal.jsonl"):      # modes follow the umask, as any file's
        assert stat.S_IMODE((run / name).stat().st_mode) == 0o666 & ~old, name


def _cli(*args: str) -> tuple[int, str, str]:
    """labrun's own entry point in this process (what the console script calls): exit code, stdout, stderr.
    Anything but an exit code (an exception escaping main) is a traceback the operator would see."""
    import contextlib

    from suregrip.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


def _one_line_or_ok(code: int, err: str, edits) -> None:
    assert code in (0, 2), (code, err[-2000:], edits)
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("labrun: error: "), (err, edits)


_table = st.just("trials.csv")
_report_edits = st.one_of(_edits, st.tuples(st.just("truncate"), _table, st.floats(0.0, 1.0)),
                          st.tuples(st.just("bytes"), _table, st.floats(0.0, 1.0), st.binary(min_size=1, max_size=8)),
                          st.tuples(st.just("delete_file"), _table))


@settings(max_examples=30, derandomize=True)
@given(edits=st.lists(_report_edits, min_size=1, max_size=3))
@example(edits=[("manifest_key", "seed", [])])                  # once a traceback (an unhashable seed)
def test_report_and_derive_on_damaged_run_files_never_give_a_traceback(interrupted, tmp_path_factory, edits):
    """A damaged run (journal, manifest or trials.csv) is reported, the damage named, or refused with one line;
    never a traceback. The run stopped at trial 2 of 4, so whatever is reported says it is incomplete."""
    run = tmp_path_factory.mktemp("damaged") / interrupted.name
    shutil.copytree(interrupted, run)
    for edit in edits:
        _apply(run, edit)
    code, out, err = _cli("derive", str(run), "--json")
    _one_line_or_ok(code, err, edits)
    if code == 0:
        d = json.loads(out)
        assert d["incomplete"], "the run stopped after trial 2 of 4: derive must say so"
        event("derived")
    code, _, err = _cli("report", str(run), "--out", str(run.parent / "report"), "--format", "html,tex")
    _one_line_or_ok(code, err, edits)
    event("reported" if code == 0 else "report refused with one line")
    if code == 0:
        html = (run.parent / "report" / "report.html").read_text(encoding="utf-8")
        assert 'id="banner-incomplete"' in html


def test_a_damaged_journal_line_is_named_in_the_report(interrupted, tmp_path):
    run = tmp_path / interrupted.name
    shutil.copytree(interrupted, run)
    lines = (run / "journal.jsonl").read_bytes().split(b"\n")
    lines[1] = b"\xff\xfe not json"
    (run / "journal.jsonl").write_bytes(b"\n".join(lines))
    code, _, err = _cli("derive", str(run))
    assert code == 0 and f"{run / 'journal.jsonl'}:2: damaged journal line" in err, err


def test_a_deleted_journal_is_named_not_passed_over(interrupted, tmp_path):
    run = tmp_path / interrupted.name
    shutil.copytree(interrupted, run)
    (run / "journal.jsonl").unlink()
    code, _, err = _cli("report", str(run), "--out", str(tmp_path / "rep"), "--format", "html")
    assert code == 0 and "no journal.jsonl beside trials.csv" in err, err
    assert "no journal.jsonl beside trials.csv" in (tmp_path / "rep" / "report.html").read_text(encoding="utf-8")
