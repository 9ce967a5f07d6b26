"""`labrun import`: grip-state trials recorded by another lab's robot stack, as a run folder like a live run's.

So `labrun report` / `labrun derive` treat them as any measured run: same trials.csv columns, the same
samples evaluated by the same `evaluate_trial`, and a manifest that says where every file came from.
"""

from __future__ import annotations

import time
from pathlib import Path

import pandas as pd

from suregrip.errors import InputError
from suregrip.gripstate.evaluation import evaluate_trial
from suregrip.protocol.loading import LoadedProtocol
from suregrip.runner import provenance
from suregrip.runner.run import RunResult
from suregrip.store.columns import BASE_COLUMNS, COLUMNS
from suregrip.store.import_index import IndexRow, sha256_of
from suregrip.store.recorded_trials import describe_span, read_trial
from suregrip.store.run_folder import RunFolder

KIND = "grip_state"


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def _import_one(folder: RunFolder, trial: int, row: IndexRow, procedure) -> dict:
    """One trial's row; a bad file fails this trial only, with the reader's one-line reason."""
    rec = procedure.recorded
    base = {"trial": trial, "rep": row.rep, "case": row.case,
            "gripper": "closed" if row.case.startswith("grasp") else "open", "file": row.file, **row.extra}
    label = str(row.path)
    folder.append("trial_start", trial=trial, rep=row.rep, factors={"case": row.case}, file=row.file)
    try:
        data = read_trial(row.path, rec, label)
        try:
            series = evaluate_trial(data.t_s, data.desired_mm, data.odometry_mm, data.var_mm2,
                                    procedure.baseline_s, procedure.window)
        except InputError as exc:
            bag = row.path.suffix.lower() != ".csv"
            hint = f" (positions read as {rec.units}: check recorded.units)" if bag else ""
            raise InputError(f"{label}: {exc}{hint}") from None
    except InputError as exc:
        folder.append("trial_error", trial=trial, attempt=1, error=str(exc))
        return {**base, "status": "failed", "error": str(exc)}
    folder.write_samples(trial, "gripstate", pd.DataFrame(series.frame()))
    folder.append("trial_read", trial=trial, span=describe_span(data), trimmed=data.n_trimmed)
    return {**base, "W_min": round(series.W_min, 4), "W_max": round(series.W_max, 4), "status": "ok", "error": None}


def check_importable(protocol: LoadedProtocol) -> None:
    """Only grip-state trials can be imported today."""
    kind = protocol.model.procedure.kind
    if kind != KIND:
        raise InputError(f"{protocol.path}: procedure kind is {kind!r}; labrun import reads grip_state trials only "
                         "(give a grip_state protocol, e.g. protocols/grip_state.yaml)")


def import_trials(protocol: LoadedProtocol, index_rows: list[IndexRow], out_dir: Path,
                  index_path: Path | None = None, operator: str | None = None) -> RunResult:
    """One run folder results/<protocol>/<stamp>/ for the trials the index lists, in index order.

    InputError (and the run marked aborted) when not one trial could be read.
    """
    check_importable(protocol)
    model = protocol.model
    if not index_rows:
        raise InputError(f"{index_path or 'index'}: no trials listed")
    procedure = model.procedure
    sources = [{"file": r.file, "path": str(r.path.resolve()), "sha256": sha256_of(r.path)} for r in index_rows]
    folder = RunFolder.create(out_dir, model.name)
    host = provenance.host()
    manifest = {
        "protocol": {"name": model.name, "title": model.title, "path": str(protocol.path),
                     "sha256": protocol.sha256, "text": protocol.text},
        "rig": None,
        "gripper": None,
        "software": provenance.software(),
        **host,
        "operator": operator or host["user"],
        "seed": None,
        "start": _now(),
        "end": None,
        "status": "running",
        "simulated": False,
        "simulated_roles": [],
        "simulation_note": None,
        "source": "measured",
        "procedure": KIND,
        "n_trials": len(index_rows),
        "imported_from": sources,
        "import_index": ({"path": str(index_path.resolve()), "sha256": sha256_of(index_path)}
                         if index_path is not None else None),
        "recorded": procedure.recorded.model_dump(mode="json"),
    }
    folder.write_manifest(manifest)
    folder.append("run_start", seed=None, n_trials=len(index_rows), imported=True)
    extra = [k for r in index_rows for k in r.extra]
    columns = BASE_COLUMNS + COLUMNS[KIND] + ["file"] + list(dict.fromkeys(extra))
    rows: list[dict] = []
    try:
        for trial, row in enumerate(index_rows, start=1):
            result = _import_one(folder, trial, row, procedure)
            folder.append("trial_end", trial=trial, rows=[result], row=result)
            rows.append(result)
            folder.write_trials(rows, columns)
    except BaseException:
        folder.update_manifest(status="aborted", end=_now())
        raise
    n_failed = sum(r["status"] == "failed" for r in rows)
    n_ok = len(rows) - n_failed
    status = "complete" if n_ok else "aborted"
    folder.update_manifest(status=status, end=_now())
    folder.append("run_end", status=status)
    if not n_ok:
        first = rows[0]["error"]
        raise InputError(f"none of the {len(rows)} recorded trial(s) could be imported (first: {first}); "
                         f"every reason is in {folder.path / 'trials.csv'}")
    return RunResult(folder, status, n_ok, n_failed, len(rows))
