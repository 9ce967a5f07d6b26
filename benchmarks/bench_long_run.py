"""Does a long run slow down as it grows? Time per trial at the start and at the end of one run.

    python benchmarks/bench_long_run.py [--trials 5000] [--keep DIR]

A pull protocol of N trials (3 inclinations x 4 pull angles x repetitions) runs on the simulated rig
in-process; the journal's trial_start / trial_end times give each trial's wall time (staging,
measuring, journal append, trials.csv and manifest writes). Printed: the median time per trial over
the first and the last 10 % of the run, and their ratio (goal: at most 1.5). Figures, not a test.
"""

from __future__ import annotations

import argparse
import io
import statistics
import tempfile
from pathlib import Path

from rich.console import Console

from suregrip.protocol.loading import load_protocol, load_rig
from suregrip.runner.run import RunOptions, start_run
from suregrip.store.run_folder import RunFolder

REPO = Path(__file__).resolve().parents[1]
PROTOCOL = """\
name: long_pull
title: A long simulated pull sweep
procedure:
  kind: pull
fixed:
  surface: cone
  fingers: "1-10"
factors:
  surface_incline_deg: [50, 60, 70]
  pull_angle_deg: [0, 30, 60, 90]
repetitions: {reps}
max_trials: {reps12}
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5000)
    ap.add_argument("--keep", type=Path, default=None, help="keep the run folder here")
    args = ap.parse_args()
    reps = max(1, round(args.trials / 12))
    with tempfile.TemporaryDirectory() as tmp:
        where = args.keep or Path(tmp)
        proto = where / "long_pull.yaml"
        proto.parent.mkdir(parents=True, exist_ok=True)
        proto.write_text(PROTOCOL.format(reps=reps, reps12=reps * 12))
        result = start_run(load_protocol(proto), load_rig(REPO / "rigs" / "sim.yaml"), where / "out", seed=1,
                           options=RunOptions(assume_yes=True, console=Console(file=io.StringIO())))
        started: dict[int, float] = {}
        spans: list[float] = []
        for e in RunFolder(result.folder.path).events():
            if e["event"] == "trial_start":
                started[e["trial"]] = e["time"]
            elif e["event"] == "trial_end" and e["trial"] in started:
                spans.append(e["time"] - started.pop(e["trial"]))
        # the gap from one trial_end to the next trial_start (tables, manifest) counts too
        ends = [e["time"] for e in RunFolder(result.folder.path).events() if e["event"] == "trial_end"]
        steps = [b - a for a, b in zip(ends, ends[1:], strict=False)]
        tenth = max(1, len(steps) // 10)
        first, last = statistics.median(steps[:tenth]), statistics.median(steps[-tenth:])
        print(f"{len(ends)} trials ({result.status}); per trial, trial_end to trial_end: first 10 % "
              f"{first * 1000:.1f} ms, last 10 % {last * 1000:.1f} ms, ratio {last / first:.2f} (goal <= 1.5); "
              f"inside a trial: median {statistics.median(spans) * 1000:.1f} ms")


if __name__ == "__main__":
    main()
