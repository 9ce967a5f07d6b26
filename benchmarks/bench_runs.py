"""How long `labrun runs` takes over 1,000 run folders (the issue's goal: under 2 s). Prints; asserts nothing.

    .venv/bin/python -m benchmarks.bench_runs [N]
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.run_folders import make_run_folders
from suregrip.store.catalogue import list_runs, open_catalogue, query

REPO = Path(__file__).resolve().parents[1]


def main(n: int = 1000, repeats: int = 5) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        t0 = time.perf_counter()
        make_run_folders(root, n)
        print(f"made {n} run folders in {time.perf_counter() - t0:.2f} s")
        inproc, joins = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            cat = open_catalogue([root])
            rows = list_runs(cat)
            inproc.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            query(cat, "SELECT m.run, count(*) FROM manifests m JOIN trials t USING (run) GROUP BY 1")
            joins.append(time.perf_counter() - t0)
            cat.close()
        assert len(rows) == n
        exe = str(Path(sys.executable).with_name("labrun"))
        cli = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run([exe, "runs", str(root), "--json"], check=True, capture_output=True, cwd=REPO,
                           env=dict(os.environ))
            cli.append(time.perf_counter() - t0)
        print(f"catalogue + listing of {n} runs, in process: median {sorted(inproc)[repeats // 2]:.2f} s "
              f"(min {min(inproc):.2f}, max {max(inproc):.2f})")
        print(f"--sql join of manifests and trials: median {sorted(joins)[repeats // 2]:.2f} s")
        print(f"`labrun runs DIR --json` end to end (Python start-up included): median "
              f"{sorted(cli)[repeats // 2]:.2f} s (min {min(cli):.2f}, max {max(cli):.2f}); goal < 2 s")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1000)
