"""Many small run folders for the catalogue's test and benchmark: manifests, trials, a journal, known counts."""

from __future__ import annotations

import json
from pathlib import Path

PROTOCOLS = ("pull_cone", "finger_combinations", "grip_state")
OPERATORS = ("ada", "ben", "chen")
RIGS = ("sim", "bench-mark10")


def make_run_folders(root: Path, n: int) -> list[dict]:
    """n run folders under root; returns what each holds (the truth a listing must reproduce)."""
    truth = []
    for i in range(n):
        protocol = PROTOCOLS[i % len(PROTOCOLS)]
        run = root / protocol / f"202612{1 + i % 28:02d}-120000-{i:06x}"
        run.mkdir(parents=True)
        operator, rig = OPERATORS[(i // 3) % len(OPERATORS)], RIGS[(i // 2) % len(RIGS)]
        simulated = rig == "sim"
        status = "aborted" if i % 10 == 0 else "complete"
        n_trials, n_failed = 4 + i % 5, i % 3
        manifest = {"protocol": {"name": protocol, "sha256": f"{i:064x}"}, "procedure": "pull",
                    "rig": {"name": rig, "text": f"name: {rig}\n"}, "operator": operator, "seed": i,
                    "simulated": simulated, "source": "measured", "status": status,
                    "start": f"2026-12-{1 + i % 28:02d}T12:00:00+0000", "end": None}
        (run / "manifest.json").write_text(json.dumps(manifest))
        lines = ["trial,rep,status,error,surface,surface_incline_deg,pull_angle_deg,fingers,n_f,n_u,peak_force_N"]
        for t in range(1, n_trials + 1):
            st = "failed" if t <= n_failed else "ok"
            lines.append(f"{t},1,{st},,cone,60,0,1-10,10,5,{10 + (i * 7 + t) % 13 / 10:.2f}")
        (run / "trials.csv").write_text("\n".join(lines) + "\n")
        notes = [f"note {i}"] if i % 7 == 0 else []
        events = [{"event": "run_start", "time": 1.0}] + [{"event": "note", "trial": None, "text": t, "time": 2.0}
                                                         for t in notes]
        (run / "journal.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))
        truth.append({"run": f"{protocol}/{run.name}", "protocol": protocol, "operator": operator, "rig": rig,
                      "source": "simulated" if simulated else "measured", "status": status,
                      "trials_ok": n_trials - n_failed, "trials_failed": n_failed, "notes": notes[0] if notes else None,
                      "start": manifest["start"], "forces": [float(x.split(",")[-1]) for x in lines[1:]]})
    return truth
