"""What the operator types at a real terminal: skip, a typo, Ctrl-C and Ctrl-D at a prompt.

labrun runs a four-trial pull protocol on a pseudo-terminal (pexpect) whose output goes through a terminal
emulator (pyte), as in tests/test_operator_terminal.py. Every answer is sent only once the child shows the
prompt it answers, so nothing here depends on how fast the machine is.
"""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path

import pexpect
import pyte
import yaml

from suregrip.runner.run import SKIPPED
from tests.conftest import REPO

KEYS = "[Enter = done, s = skip] >"
COLUMNS, ROWS = 80, 60


def _protocol(tmp_path: Path) -> Path:
    """pull_cone.yaml with two inclines, two pull angles and one repetition: 4 trials, 2 cone changes."""
    doc = yaml.safe_load((REPO / "protocols" / "pull_cone.yaml").read_text())
    doc["factors"] = {"surface_incline_deg": [50, 60], "pull_angle_deg": [0, 90]}
    doc["repetitions"] = 1
    path = tmp_path / "pull_small.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))
    return path


class Terminal:
    """labrun on a pty of 80 columns, seen through a terminal emulator."""

    def __init__(self, tmp_path: Path, *args: str) -> None:
        self.screen = pyte.Screen(COLUMNS, ROWS)
        self.stream = pyte.ByteStream(self.screen)
        self.text = ""
        env = {"TERM": "xterm", "PATH": "/usr/bin:/bin"}
        if os.environ.get("PYTHONPATH"):
            env["PYTHONPATH"] = os.environ["PYTHONPATH"]
        exe = str(Path(sys.executable).with_name("labrun"))
        self.child = pexpect.spawn(exe, list(args), dimensions=(ROWS, COLUMNS), env=env, cwd=str(tmp_path),
                                   timeout=300)

    def _feed(self, data: bytes) -> None:
        self.stream.feed(data)
        self.text += data.decode(errors="replace")

    def prompt(self) -> bool:
        """Wait for the next prompt (True) or the end (False)."""
        found = self.child.expect([re.escape(KEYS.encode()), pexpect.EOF])
        self._feed(self.child.before + (self.child.after if found == 0 else b""))
        return found == 0

    def answer(self, *answers: bytes) -> None:
        """Each answer at the next prompt, in turn."""
        for a in answers:
            assert self.prompt(), self.text[-3000:]
            self.child.send(a)

    def finish(self) -> int:
        """Enter at every prompt until the child ends; its exit code."""
        while self.prompt():
            self.child.send(b"\r")
        self.child.close()
        return self.child.exitstatus

    def lines(self) -> list[str]:
        return [line.rstrip() for line in self.screen.display]


def _run_folder(out: Path) -> Path:
    (manifest,) = out.glob("*/*/manifest.json")
    return manifest.parent


def _journal(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "journal.jsonl").read_text().splitlines()]


def _says_resume(text: str, run: Path, *more: str) -> bool:
    """The output names the resume command of this run (however the terminal wrapped it)."""
    return "".join(["labrunresume", str(run), *more]) in "".join(text.split())


def test_s_skips_the_trial_and_a_typo_is_asked_again(tmp_path):
    out = tmp_path / "out"
    term = Terminal(tmp_path, "run", str(_protocol(tmp_path)), "--seed", "3", "--out", str(out))
    # setup, the 50° cone, trial 1: skip; trial 2: a typo, then Enter
    term.answer(b"\r", b"\r", b"s\r", b"xyz\r")
    assert term.prompt()
    assert "'xyz' is not an answer: press Enter when done, or s to skip" in term.text
    term.child.send(b"\r")
    code = term.finish()
    run = _run_folder(out)
    rows = {r["trial"]: r for r in (e["rows"][0] for e in _journal(run) if e["event"] == "trial_end")}
    assert rows[1]["status"] == "failed" and rows[1]["error"] == SKIPPED
    assert all(rows[t]["status"] == "ok" for t in (2, 3, 4)), rows
    assert "peak_force_N" not in rows[1]                  # the skipped trial never pulled
    assert not (run / "samples" / "trial0001_force.parquet").exists()
    # the cone was changed before the skip: trial 2 on the same cone does not ask for it again
    assert term.text.count("clamp the 50° cone") == 1
    assert code == 1                                      # a trial did not run; the run says how to redo it
    assert _says_resume(term.text, run, "--retry-failed")


def test_ctrl_c_at_the_setup_prompt_leaves_a_resumable_aborted_run(tmp_path):
    out = tmp_path / "out"
    term = Terminal(tmp_path, "run", str(_protocol(tmp_path)), "--seed", "3", "--out", str(out))
    assert term.prompt()
    term.child.sendintr()
    code = term.finish()
    run = _run_folder(out)
    assert code == 130, term.text[-2000:]
    assert json.loads((run / "manifest.json").read_text())["status"] == "aborted"
    assert "interrupted before trial 1" in term.text and _says_resume(term.text, run)
    assert "Traceback" not in term.text


def test_ctrl_d_at_a_prompt_stops_the_run_aborted_and_says_how_to_resume(tmp_path):
    out = tmp_path / "out"
    term = Terminal(tmp_path, "run", str(_protocol(tmp_path)), "--seed", "3", "--out", str(out))
    term.answer(b"\r", b"\r", b"\r")                     # setup, the 50° cone, trial 1
    assert term.prompt()                                  # trial 2
    term.child.sendeof()
    code = term.finish()
    run = _run_folder(out)
    assert code == 1, term.text[-2000:]
    assert json.loads((run / "manifest.json").read_text())["status"] == "aborted"
    ends = [e for e in _journal(run) if e["event"] == "trial_end"]
    assert ends[0]["trial"] == 1 and ends[0]["rows"][0]["status"] == "ok"
    assert ends[-1]["row"] == {"trial": 2, "status": "aborted"}
    assert "Ctrl-D" in term.text and _says_resume(term.text, run)
    assert "Traceback" not in term.text


def test_nothing_is_drawn_on_a_prompt_line_after_ctrl_c(tmp_path):
    """The live region must not come back over the prompt the operator interrupted."""
    out = tmp_path / "out"
    term = Terminal(tmp_path, "run", str(_protocol(tmp_path)), "--seed", "3", "--out", str(out))
    term.answer(b"\r", b"\r", b"\r")
    assert term.prompt()
    term.child.sendintr()
    term.finish()
    prompt_lines = [line for line in term.lines() if KEYS in line]
    assert prompt_lines and all(line.split(KEYS)[1].strip() in ("", "^C") for line in prompt_lines), \
        "\n".join(term.lines())
    assert not any("━" in line for line in term.lines()), "\n".join(term.lines())


def test_the_summary_table_fits_the_terminal_it_is_printed_on(monkeypatch, capsys):
    """At a terminal narrower than 100 columns the end-of-run table is not drawn wider than the screen (each
    line would wrap into the next and break the table's frame); into a pipe it keeps 100 columns."""
    import pandas as pd

    from suregrip.report.console import print_frame

    df = pd.DataFrame({"θ_s [°]": [50, 60, 70], **{f"θ_p = {a}°": ["21.62 ± 0.18 (4)"] * 3 for a in (0, 30, 60, 90)}})
    note = "SIMULATED gauge, servo: these values come from the simulated bench, not measured."
    monkeypatch.setenv("TTY_COMPATIBLE", "1")        # rich: standard output is a terminal
    monkeypatch.setenv("COLUMNS", "80")
    print_frame("Mean pull force F_p [N] (cf. Table I)", df, note)
    shown = capsys.readouterr().out
    assert max(len(line) for line in re.sub(r"\x1b\[[0-9;?]*[a-zA-Z]", "", shown).splitlines()) <= 80, shown
    monkeypatch.delenv("TTY_COMPATIBLE")
    print_frame("Mean pull force F_p [N] (cf. Table I)", df, note)
    piped = capsys.readouterr().out
    assert note in piped and "21.62 ± 0.18 (4)" in piped         # nothing folded into a narrow pipe
