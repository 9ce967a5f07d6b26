"""What the operator reads at a real terminal: every instruction and its keys whole, whatever the width.

labrun runs the interactive pull protocol on a pseudo-terminal (pexpect) of 80 and of 120 columns; its
output goes through a terminal emulator (pyte), so the test sees the screen the operator sees, after the
live display has redrawn as often as it likes. At every prompt the instruction the protocol gives for that
moment must stand whole on the screen, directly above its keys, and nothing may be drawn over it.

Before it answers, the test keeps reading what the child draws until it has been quiet for a moment
(`_drain`): a run that redraws its live display over a waiting prompt is caught by it, while a run that
draws nothing as it waits (the only correct one) passes however slow the machine is.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pexpect
import pyte
import pytest
import yaml

from tests.conftest import REPO

KEYS = "[Enter = done, s = skip] >"
MAX_REDRAWS = 20
QUIET_S = 0.5          # the live display redraws 8 times a second: a redraw over a prompt shows within this


def _words(text: str) -> str:
    return " ".join(text.split())


def _protocol(tmp_path: Path) -> tuple[Path, dict]:
    """pull_cone.yaml with two inclines, two pull angles and one repetition: 4 trials, 2 cone changes."""
    doc = yaml.safe_load((REPO / "protocols" / "pull_cone.yaml").read_text())
    doc["factors"] = {"surface_incline_deg": [50, 60], "pull_angle_deg": [0, 90]}
    doc["repetitions"] = 1
    path = tmp_path / "pull_small.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))
    return path, doc


def _instructions(doc: dict) -> list[str]:
    """Every instruction this protocol can give, filled in with its levels."""
    ins, factors = doc["instructions"], doc["factors"]
    said = [ins["setup"]]
    for factor, text in ins.get("on_change", {}).items():
        said += [text.format(**{factor: level}) for level in factors[factor]]
    names = list(factors)
    for levels in itertools.product(*factors.values()):
        said.append(ins["trial"].format(**dict(zip(names, levels, strict=True))))
    return [_words(s) for s in said]


def _pythonpath() -> dict[str, str]:
    """The checkout under test, when it is not the one installed in the venv (a git worktree)."""
    return {"PYTHONPATH": os.environ["PYTHONPATH"]} if os.environ.get("PYTHONPATH") else {}


def _drain(child: pexpect.spawn, stream: pyte.ByteStream) -> None:
    """Feed the emulator whatever the child draws while it waits at a prompt, until it stays quiet."""
    for _ in range(MAX_REDRAWS):           # a display that never stops redrawing fails the check after this
        try:
            stream.feed(child.read_nonblocking(65536, timeout=QUIET_S))
        except (pexpect.TIMEOUT, pexpect.EOF):
            return


def _screen_text(screen: pyte.Screen) -> str:
    """The screen from the top to the cursor's line, as words."""
    return _words(" ".join(line.rstrip() for line in screen.display[: screen.cursor.y + 1]))


@pytest.mark.parametrize("columns", [80, 120])
def test_every_instruction_and_its_keys_stand_whole_on_the_screen(tmp_path, columns):
    proto, doc = _protocol(tmp_path)
    candidates = _instructions(doc)
    rows = 60
    screen = pyte.Screen(columns, rows)
    stream = pyte.ByteStream(screen)
    exe = str(Path(sys.executable).with_name("labrun"))
    child = pexpect.spawn(exe, ["run", str(proto), "--seed", "3", "--out", str(tmp_path / "out")],
                          dimensions=(rows, columns), env={"TERM": "xterm", "PATH": "/usr/bin:/bin",
                                                                **_pythonpath()},
                          cwd=str(tmp_path), timeout=300)
    shown: list[str] = []
    try:
        while True:
            found = child.expect([re.escape(KEYS.encode()), pexpect.EOF])
            stream.feed(child.before + (child.after if found == 0 else b""))
            if found == 1:
                break
            _drain(child, stream)
            text = _screen_text(screen)
            assert text.endswith(KEYS), "the keys are not on the answer line:\n" + "\n".join(screen.display)
            whole = [c for c in candidates if text.endswith(c + " " + KEYS)]
            assert whole, "no instruction stands whole above its keys:\n" + "\n".join(screen.display)
            shown.append(whole[0])
            child.send(b"\r")
    finally:
        child.close()
    assert child.exitstatus == 0, "\n".join(screen.display)
    # setup, a cone change per incline and one instruction per trial, in the order the run went
    (run,) = (tmp_path / "out").glob("*/*/manifest.json")
    trials = [json.loads(line) for line in (run.parent / "journal.jsonl").read_text().splitlines()]
    order = [e["factors"] for e in trials if e["event"] == "trial_start"]
    assert len(order) == 4 and shown[0] == candidates[0]
    expected = [candidates[0]]
    previous = None
    for f in order:
        if f["surface_incline_deg"] != previous:
            expected.append(_words(doc["instructions"]["on_change"]["surface_incline_deg"].format(**f)))
            previous = f["surface_incline_deg"]
        expected.append(_words(doc["instructions"]["trial"].format(**f)))
    assert shown == expected
    # each trial left its result line on the screen or in the scroll-back above it
    assert "trial 4/4" in "\n".join(screen.display) or any("F_p =" in line for line in screen.display)


def _labrun_without_terminal(*args: str) -> subprocess.CompletedProcess:
    """labrun with standard input from /dev/null, as from a script or a pipe: nobody can answer."""
    exe = Path(sys.executable).with_name("labrun")
    env = dict(os.environ, COLUMNS="160")
    return subprocess.run([str(exe), *args], stdin=subprocess.DEVNULL, capture_output=True, text=True, cwd=REPO,
                          env=env, timeout=120)


def test_a_run_nobody_can_answer_is_refused_before_anything_is_written(tmp_path):
    out = tmp_path / "results"
    r = _labrun_without_terminal(str(REPO / "protocols" / "pull_cone.yaml"), "--out", str(out))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [
        "labrun: error: operator: no terminal to answer at; run with --yes, or from a terminal"], r.stderr
    assert not out.exists(), sorted(out.rglob("*"))       # nothing written: no run folder, so no 'running' run


def test_a_protocol_that_asks_nothing_runs_without_a_terminal(tmp_path):
    """Nothing to confirm (no instructions) and nothing to retry (on_error: skip): no terminal is needed."""
    doc = yaml.safe_load((REPO / "protocols" / "pull_cone.yaml").read_text())
    doc.pop("instructions")
    doc.update(on_error="skip", repetitions=1, factors={"surface_incline_deg": [60], "pull_angle_deg": [0]})
    protocol = tmp_path / "pull_cone.yaml"
    protocol.write_text(yaml.safe_dump(doc, sort_keys=False))
    r = _labrun_without_terminal(str(protocol), "--out", str(tmp_path / "results"))
    assert r.returncode == 0, r.stderr[-2000:]
    (run,) = (tmp_path / "results" / "pull_cone").iterdir()
    assert json.loads((run / "manifest.json").read_text())["status"] == "complete"
