"""README's picture of the terminal during a run: labrun on a pseudo-terminal, its screen as SVG.

    .venv/bin/python scripts/terminal_picture.py [--out docs/images/terminal_run.svg] [--columns 100]

Runs protocols/pull_cone.yaml (one repetition) without --yes on a rig of peers (a Mark-10 gauge peer
pulling for about a second, a Dynamixel peer, a recorded camera), answers the operator's prompts, and
keeps two screens: one during a pull (force now, peak so far, the running table of factor cells) and one
at the next prompt (the instruction and its keys whole, the results so far above it). pyte plays the
terminal; rich writes the SVG. A picture for people, not a test.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path

import pexpect
import pyte
import yaml
from rich.console import Console
from rich.text import Text

from suregrip.sim.peers.dynamixel import DynamixelPeer
from suregrip.sim.peers.launch import OBSTACLE_POSITION
from suregrip.sim.peers.load import PullCycle
from suregrip.sim.peers.mark10 import Mark10Peer

REPO = Path(__file__).resolve().parents[1]
KEYS = re.escape(b"skip] > ")
RIG = """name: peers
gripper: {repo}/rigs/psg10.yaml
camera: {{driver: playback, files: [{repo}/rigs/recordings/cone60.db3]}}
gauge: {{driver: mark10, port: {gauge}}}
servo: {{driver: dynamixel, port: {servo}, id: 1, open_position: 2048, close_position: 3072,
        grip_current_mA: 300, grip_detect_mA: 150}}
"""


def _text(screen: pyte.Screen) -> Text:
    """The emulator's screen with its colours and bold, trailing blank lines dropped."""
    out = Text()
    rows = [y for y in range(screen.lines) if "".join(c.data for c in screen.buffer[y].values()).strip()]
    for y in range(0, (max(rows) + 1) if rows else 0):
        line = screen.buffer[y]
        for x in range(screen.columns):
            c = line[x]
            style = " ".join(s for s in ("bold" if c.bold else "", c.fg if c.fg != "default" else "") if s)
            out.append(c.data, style=style or None)
        out.rstrip()
        out.append("\n")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "images" / "terminal_run.svg")
    ap.add_argument("--columns", type=int, default=100)
    args = ap.parse_args()
    doc = yaml.safe_load((REPO / "protocols" / "pull_cone.yaml").read_text())
    doc["repetitions"] = 1
    rows = 22
    with tempfile.TemporaryDirectory() as tmp, Mark10Peer(load=PullCycle(peak_N=14.0, rise_s=1.2, seed=5)) as gauge, \
            DynamixelPeer({1: "XL330-M288"}, obstacle_position={1: OBSTACLE_POSITION}) as servo:
        proto = Path(tmp) / "pull_cone.yaml"
        proto.write_text(yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))
        rig = Path(tmp) / "peers.yaml"
        rig.write_text(RIG.format(repo=REPO, gauge=gauge.port, servo=servo.port))
        screen = pyte.Screen(args.columns, rows)
        stream = pyte.ByteStream(screen)
        child = pexpect.spawn(str(Path(sys.executable).with_name("labrun")),
                              ["run", str(proto), "--rig", str(rig), "--seed", "3", "--out", str(Path(tmp) / "out")],
                              dimensions=(rows, args.columns), env={"TERM": "xterm-256color", "PATH": "/usr/bin:/bin"},
                              timeout=120)
        at_prompt = during_pull = None
        answered = 0
        while at_prompt is None or during_pull is None:
            child.expect(KEYS)
            stream.feed(child.before + child.after)
            if answered >= 8 and at_prompt is None:
                at_prompt = _text(screen)
            child.send(b"\r")
            answered += 1
            if answered >= 8 and during_pull is None:
                ended = [int(m.group(1)) for line in screen.display if (m := re.match(r"trial (\d+)/.* ok ", line))]
                running = f"trial {max(ended, default=0) + 1}/"
                while not any(line.startswith(running) and (m := re.search(r"peak\s+([\d.]+) N", line))
                              and float(m.group(1)) > 8 for line in screen.display):
                    stream.feed(child.read_nonblocking(65536, timeout=60))
                during_pull = _text(screen)
        child.terminate(force=True)
    console = Console(record=True, width=args.columns, file=open("/dev/null", "w"))  # noqa: SIM115
    console.print(during_pull)
    console.rule("at the next prompt the live lines step aside", style="dim")
    console.print(at_prompt)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    console.save_svg(str(args.out),
                     title="labrun protocols/pull_cone.yaml --rig peers.yaml (Mark-10 and Dynamixel peers)")
    print(args.out)


if __name__ == "__main__":
    main()
