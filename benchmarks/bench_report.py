"""Time from run folders to a finished report: analyse + write_report (HTML, PDF, LaTeX).

    python benchmarks/bench_report.py [--trials 10000] [--keep DIR]

Two cases, each timed by stage:

- large: a synthetic pull_cone run folder with N pull trials (Table I design, forces scattered about the paper's
  means, ~1 % failed trials, no force samples) written with a manifest like the runner's. Goal: load + analyse +
  report under 5 s for 10,000 trials.
- realistic: one simulated pull_cone run (48 trials, a force trace each) made by the runner as
  `labrun protocols/pull_cone.yaml --yes --seed 1` makes it, reported beside results/paper: the force traces give
  ~14 figures, each an SVG and a PDF file, which is where a real report spends its time. Timed in this process
  and as `labrun report RUN --compare results/paper` in a fresh one (imports included, what an operator waits).

This prints figures; it asserts nothing.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from suregrip import __version__

REPO = Path(__file__).resolve().parents[1]
PROTOCOL = REPO / "protocols" / "pull_cone.yaml"
TABLE_I = {50: (5.35, 7.83, 8.40, 10.73), 60: (11.75, 15.15, 23.20, 17.75), 70: (20.75, 24.10, 33.13, 47.78)}
ANGLES = (0, 30, 60, 90)


def synthetic_run(root: Path, n_trials: int, seed: int = 1) -> Path:
    """A pull_cone run folder with n_trials simulated pulls, as the runner would leave it."""
    rng = np.random.default_rng(seed)
    cells = [(s, a, f) for s, fs in TABLE_I.items() for a, f in zip(ANGLES, fs, strict=True)]
    idx = rng.permutation(np.arange(n_trials) % len(cells))
    incline = np.array([cells[i][0] for i in idx])
    angle = np.array([cells[i][1] for i in idx])
    mean = np.array([cells[i][2] for i in idx])
    force = np.round(mean * (1 + 0.08 * rng.standard_normal(n_trials)), 4)
    failed = rng.random(n_trials) < 0.01
    rep = np.zeros(n_trials, int)
    counts: dict[int, int] = {}
    for k, i in enumerate(idx):
        counts[i] = counts.get(i, 0) + 1
        rep[k] = counts[i]
    df = pd.DataFrame({
        "trial": np.arange(1, n_trials + 1), "rep": rep, "status": np.where(failed, "failed", "ok"),
        "error": np.where(failed, "gauge: no reading within 2 s (simulated fault)", ""),
        "surface": "cone", "surface_incline_deg": incline, "pull_angle_deg": angle, "fingers": "1-10",
        "n_f": 10, "n_u": 5, "peak_force_N": np.where(failed, np.nan, force)})
    run = root / "pull_cone" / "20260101-000000-bench0"
    (run / "samples").mkdir(parents=True)
    df.to_csv(run / "trials.csv", index=False)
    text = PROTOCOL.read_text()
    manifest = {
        "protocol": {"name": "pull_cone", "title": "Pull-off force on a sandpaper cone (Table I), synthetic",
                     "path": "protocols/pull_cone.yaml", "sha256": hashlib.sha256(text.encode()).hexdigest(),
                     "text": text},
        "rig": {"name": "sim", "path": str(REPO / "rigs" / "sim.yaml"), "text": ""},
        "gripper": {"name": "PSG-10", "finger_count": 10, "first_finger_deg": 18.0,
                    "upper_fingers": [1, 2, 3, 4, 5]},
        "software": {"version": __version__, "git_commit": None, "git_dirty": None, "python": ""},
        "host": "bench", "user": "bench", "operator": "bench", "seed": seed,
        "start": "2026-01-01T00:00:00+0000", "end": "2026-01-01T08:00:00+0000", "status": "complete",
        "simulated": True, "simulation_note": "synthetic trials for the report benchmark", "source": "measured",
        "procedure": "pull", "n_trials": n_trials,
        "devices": {"gauge": "synthetic"},
    }
    (run / "manifest.json").write_text(json.dumps(manifest, indent=1))
    return run


def simulated_run(root: Path, seed: int = 1) -> Path:
    """One pull_cone run on the simulated rig (48 trials, a force trace each), made by the runner as labrun makes it."""
    from rich.console import Console

    from suregrip.protocol.loading import check_protocol_against_rig, load_protocol, load_rig, resolve_rig_path
    from suregrip.runner.run import RunOptions, start_run

    protocol = load_protocol(PROTOCOL)
    rig = load_rig(resolve_rig_path(None, protocol))
    check_protocol_against_rig(protocol, rig)
    options = RunOptions(assume_yes=True, console=Console(quiet=True))      # the operator's prompts unprinted
    return Path(start_run(protocol, rig, root, seed, options).folder.path)


def labrun_report_s(run: Path, out: Path) -> float:
    """Wall time of `labrun report RUN --out OUT --compare results/paper` in a fresh Python (imports included),
    with the suregrip this process imported (run outside the repository, whose folder would come first)."""
    import suregrip

    here = str(Path(suregrip.__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([here, os.environ.get("PYTHONPATH", "")])}
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", "from suregrip.cli import run; run()", "report", str(run), "--out", str(out),
                    "--compare", str(REPO / "results" / "paper")], check=True, cwd=out.parent, env=env,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def realistic(root: Path) -> None:
    """The realistic case: a simulated run with force samples, reported beside the papers' values."""
    from suregrip.analysis.analyse import analyse
    from suregrip.report.writer import write_report
    from suregrip.store.reading import load_runs

    t = time.perf_counter()
    run = simulated_run(root / "results")
    run_s = time.perf_counter() - t
    t = time.perf_counter()
    result = analyse(load_runs([run]))
    paper = analyse(load_runs([REPO / "results" / "paper"]))
    analyse_s = time.perf_counter() - t
    t = time.perf_counter()
    written = write_report(result, root / "report" / "realistic", compare=paper)
    report_s = time.perf_counter() - t
    cli_s = labrun_report_s(run, root / "report" / "cli")
    figures = written.get("figures", [])
    print(f"simulated pull_cone run, {len(result.runs[0].trials)} trials with force samples, "
          f"compared with results/paper")
    print(f"  the run itself (simulated rig)      {run_s:6.2f} s")
    print(f"  load_runs + analyse (both)          {analyse_s:6.2f} s")
    print(f"  write_report html+pdf+tex (warm)    {report_s:6.2f} s   ({len(figures) // 2} figures, "
          f"each .svg and .pdf)")
    print(f"  labrun report (fresh process)       {cli_s:6.2f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10_000)
    ap.add_argument("--keep", type=Path, default=None, help="write the run and report here instead of a temp dir")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory(prefix="bench_report_") as tmp:
        root = args.keep or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        run = synthetic_run(root / "results", args.trials)

        t = time.perf_counter()
        from suregrip.analysis.analyse import analyse
        from suregrip.report.writer import write_report
        from suregrip.store.reading import load_runs
        import_s = time.perf_counter() - t

        t = time.perf_counter()
        runs = load_runs([run])
        load_s = time.perf_counter() - t
        t = time.perf_counter()
        result = analyse(runs)
        analyse_s = time.perf_counter() - t

        out = root / "report"
        t = time.perf_counter()
        written = write_report(result, out / "all")        # cold: the first call loads matplotlib and weasyprint
        all_s = time.perf_counter() - t
        stages = {}
        for fmt in ("html", "pdf", "tex"):
            t = time.perf_counter()
            write_report(result, out / fmt, formats={fmt})
            stages[fmt] = time.perf_counter() - t
        t = time.perf_counter()
        write_report(result, out / "again")
        warm_s = time.perf_counter() - t

        rows = len(result.tables["table_i"].frame) if "table_i" in result.tables else 0
        print(f"{args.trials} pull trials ({runs[0].n_failed} failed), Table I with {rows} rows, "
              f"{len(result.messages)} message(s)")
        print(f"  imports (analysis, store, report)  {import_s:6.2f} s")
        print(f"  load_runs                          {load_s:6.2f} s")
        print(f"  analyse                            {analyse_s:6.2f} s")
        print(f"  write_report html+pdf+tex (cold)   {all_s:6.2f} s")
        for fmt, s in stages.items():
            print(f"  write_report {fmt:<5} alone (warm)     {s:6.2f} s")
        print(f"  write_report html+pdf+tex (warm)   {warm_s:6.2f} s")
        total = load_s + analyse_s + all_s
        print(f"  load + analyse + report (cold)     {total:6.2f} s   (goal < 5 s: {'met' if total < 5 else 'MISSED'})")
        print(f"  files: {written['html'].stat().st_size // 1024} KiB html, {written['pdf'].stat().st_size // 1024} "
              f"KiB pdf, {len(written['tex'])} tex")
        realistic(root / "realistic")
        if args.keep:
            print(f"  kept in {root}")


if __name__ == "__main__":
    main()
