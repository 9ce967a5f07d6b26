"""The run loop: trial by trial, operator first, devices next, everything recorded before moving on.

Ctrl-C ends the trial in progress as aborted and leaves the run resumable; `labrun resume` reads the
journal, skips every trial that ended, and runs the rest with the same seed and order.
"""

from __future__ import annotations

import contextlib
import errno
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from suregrip.devices.interfaces import DeviceError
from suregrip.errors import InputError, SureGripError
from suregrip.protocol.design import Trial, check_seed, expand
from suregrip.runner import provenance
from suregrip.runner.bench import build_bench
from suregrip.runner.procedures import PROCEDURES, Context, TrialFailed
from suregrip.store.columns import BASE_COLUMNS, COLUMNS
from suregrip.store.run_folder import RunFolder
from suregrip.store.run_lock import RunLock, writer


class RunInterrupted(SureGripError):
    """Ctrl-C: the trial in progress is marked aborted; the run can be resumed."""


@dataclass
class RunResult:
    folder: RunFolder
    status: str
    n_ok: int
    n_failed: int
    n_total: int


def _fill(text: str | None, condition: dict) -> str | None:
    if not text:
        return None
    try:
        return text.format(**condition)
    except (KeyError, IndexError, ValueError):
        return text


def start_run(protocol, rig, results_dir: Path, seed: int | None, assume_yes: bool,
              operator_name: str | None = None, console: Console | None = None) -> RunResult:
    seed = check_seed(seed) if seed is not None else (protocol.model.order.seed or 0)
    try:
        folder = RunFolder.create(results_dir, protocol.model.name)
    except OSError as exc:
        raise InputError(f"{results_dir}: cannot make a run folder there ({exc.strerror}: {exc.filename}); "
                         "give --out a folder you can write to") from None
    sim_roles = rig.model.simulated_roles(protocol.model.procedure.kind, protocol.model.procedure)
    manifest = {
        "protocol": {"name": protocol.model.name, "title": protocol.model.title,
                     "path": str(Path(protocol.path).resolve()), "sha256": protocol.sha256, "text": protocol.text},
        "rig": {"name": rig.model.name, "path": str(Path(rig.path).resolve()), "text": rig.text},
        "gripper": rig.gripper.model_dump(mode="json"),
        "software": provenance.software(),
        **provenance.host(),
        "operator": operator_name or provenance.host()["user"],
        "seed": seed,
        "start": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "end": None,
        "status": "running",
        "simulated": bool(sim_roles),
        "simulated_roles": sim_roles,
        "simulation_note": (f"simulated {', '.join(sim_roles)}: pull forces are calibrated on the published means "
                            "of paper 000 (Tables I, II, Sec. V-D) with trial-to-trial scatter, scenes are rendered; "
                            "they are not measurements")
        if sim_roles else None,
        "source": "measured",
        "procedure": protocol.model.procedure.kind,
        "n_trials": protocol.model.n_trials(),
    }
    with RunLock(folder.path), _storage_errors(folder):
        folder.write_manifest(manifest)
        folder.append("run_start", seed=seed, n_trials=manifest["n_trials"])
        return continue_run(folder, protocol, rig, seed, assume_yes, console)


#: what a full disk or a read-only folder raises when the run store writes
_STORAGE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EACCES, errno.EPERM, errno.ENOTDIR}


@contextlib.contextmanager
def _storage_errors(folder: RunFolder) -> Iterator[None]:
    """A full disk or a run folder that cannot be written is one line: what failed, and that the run resumes.

    Only errors of the store's own files, or of the kinds a full or read-only disk gives, are turned into
    that line; any other OSError is not the store's and goes on as it is.
    """
    try:
        yield
    except OSError as exc:
        where = Path(exc.filename) if isinstance(exc.filename, str) else None
        ours = where is not None and folder.path.resolve() in (where.resolve(), *where.resolve().parents)
        if not ours and exc.errno not in _STORAGE_ERRNOS:
            raise
        raise InputError(f"{where or folder.path}: cannot write the run ({exc.strerror or exc}); every trial "
                         f"recorded before this is kept: free space or fix permissions, then labrun resume "
                         f"{folder.path}") from None


def continue_run(folder: RunFolder, protocol, rig, seed: int, assume_yes: bool,
                 console: Console | None = None, lenient: bool = False) -> RunResult:
    console = console or Console(stderr=True, width=max(Console(stderr=True).width, 120))
    model = protocol.model
    trials = expand(model, seed)
    kind = model.procedure.kind
    columns = BASE_COLUMNS + [c for c in COLUMNS[kind]]
    columns += [f for f in list(model.factors) + list(model.fixed) if f not in columns]
    done = folder.finished_rows_all(lenient)
    bench = build_bench(rig, seed, assume_yes)
    op = bench.operator
    me = writer()                         # pid and host of this process; the heartbeat is its last trial
    folder.update_manifest(status="running", devices=bench.identities(), writer={**me, "heartbeat": None})
    todo = [t for t in trials if t.trial not in done]
    if not todo:
        return _finish(folder, done, columns, len(trials))
    _write_table(folder, done, columns)   # the table as the journal has it (a crash can leave it a trial behind)
    if model.instructions.setup and not done:
        op.confirm(_fill(model.instructions.setup, {}) or "")
    previous: dict | None = None
    status = "complete"
    progress = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                        TimeRemainingColumn(), TextColumn("{task.fields[info]}"), console=console,
                        transient=False)
    with progress:
        task = progress.add_task(model.name, total=len(trials), completed=len(trials) - len(todo), info="")
        for trial in todo:
            cond = trial.condition(model)
            label = ", ".join(f"{k}={v}" for k, v in trial.factors.items())
            try:
                progress.update(task, info=f"trial {trial.trial}/{len(trials)} rep {trial.rep} {label}")
                _instruct(op, model, trial, cond, previous)
                rows = _run_trial(folder, bench, rig, model, trial, cond, progress, task)
                folder.append("trial_end", trial=trial.trial, rows=rows, row=rows[0])
                done[trial.trial] = rows
                if not folder.append_trials(rows):
                    _write_table(folder, done, columns)
                folder.update_manifest(writer={**me, "heartbeat": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
            except KeyboardInterrupt:
                # whatever this trial had reached, it counts as not done; resume runs it again
                folder.append("trial_end", trial=trial.trial, row={"trial": trial.trial, "status": "aborted"})
                done.pop(trial.trial, None)
                folder.update_manifest(status="aborted", end=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
                _write_table(folder, done, columns)
                bench.close()
                raise RunInterrupted(f"interrupted at trial {trial.trial}; nothing recorded is lost. "
                                     f"Continue with: labrun resume {folder.path}") from None
            previous = cond
            progress.advance(task)
            if rows[0]["status"] == "failed" and model.on_error == "abort":
                status = "aborted"
                op.note(f"trial {trial.trial} failed ({rows[0]['error']}); on_error: abort")
                break
    bench.close()
    if status == "aborted":
        folder.update_manifest(status="aborted", end=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
        return _summary(folder, done, len(trials), "aborted")
    return _finish(folder, done, columns, len(trials))


def _instruct(op, model, trial: Trial, cond: dict, previous: dict | None) -> None:
    for factor, text in model.instructions.on_change.items():
        if previous is None or previous.get(factor) != cond.get(factor):
            op.confirm(_fill(text, cond) or "")
    if model.instructions.trial and not op.assume_yes:   # with --yes the progress line says it already
        op.confirm(_fill(model.instructions.trial, cond) or "")


def _run_trial(folder, bench, rig, model, trial: Trial, cond: dict, progress, task) -> list[dict]:
    base = {"trial": trial.trial, "rep": trial.rep, **cond}
    folder.append("trial_start", trial=trial.trial, rep=trial.rep, factors=trial.factors)
    if bench.world is not None:
        bench.world.stage(trial.trial, cond, model.procedure)
        if rig.model.pace_s:
            time.sleep(rig.model.pace_s)
    ctx = Context(bench, folder, rig.gripper, model.procedure, trial.trial, cond,
                  live=lambda text: progress.update(task, info=text))
    attempts = 0
    while True:
        attempts += 1
        try:
            rows = PROCEDURES[model.procedure.kind](ctx)
            return [{**base, **r, "status": "ok", "error": None} for r in rows]
        except TrialFailed as exc:
            return [{**base, "status": "failed", "error": str(exc)}]
        except (DeviceError, InputError) as exc:
            folder.append("trial_error", trial=trial.trial, attempt=attempts, error=str(exc))
            if model.on_error == "pause" and attempts == 1 and not bench.operator.assume_yes:
                if bench.operator.confirm(f"trial {trial.trial}: {exc}. Fix it and press Enter to retry"):
                    continue
            bench.operator.note(f"trial {trial.trial} failed: {exc}")
            return [{**base, "status": "failed", "error": str(exc)}]


def _write_table(folder: RunFolder, done: dict[int, list[dict]], columns: list[str]) -> None:
    """trials.csv from the finished trials held in memory (the journal is read once, at the start)."""
    folder.write_trials([r for rs in done.values() for r in rs], columns)


def _summary(folder: RunFolder, done: dict, n_total: int, status: str) -> RunResult:
    n_failed = sum(1 for rs in done.values() if rs[0].get("status") == "failed")
    return RunResult(folder, status, len(done) - n_failed, n_failed, n_total)


def _finish(folder: RunFolder, done: dict, columns: list[str], n_total: int) -> RunResult:
    _write_table(folder, done, columns)
    folder.update_manifest(status="complete", end=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
    folder.append("run_end", status="complete")
    return _summary(folder, done, n_total, "complete")


def resume_run(path: str | Path, assume_yes: bool, force: bool, console: Console | None = None) -> RunResult:
    """Continue a run as its only writer (RunLock): a run still going, or a second resume, is refused."""
    folder = RunFolder.open(path)
    with RunLock(folder.path), _storage_errors(folder):
        folder.remove_stale_temps()
        return _resume_locked(folder, assume_yes, force, console)


def _resume_locked(folder: RunFolder, assume_yes: bool, force: bool, console: Console | None) -> RunResult:
    from suregrip.protocol.loading import load_protocol, load_rig

    m = folder.read_manifest()
    if m.get("imported_from") is not None:
        raise InputError(f"{folder.path}: an imported run (labrun import) cannot be resumed; run labrun import again")
    if not folder.has_journal() and (folder.path / "trials.csv").is_file():
        raise InputError(f"{folder.path / 'journal.jsonl'}: missing while trials.csv holds trials; resuming would "
                         "run them again: restore the journal, or start a new run")
    if m.get("status") == "complete":
        raise InputError(f"{folder.path}: this run is already complete; start a new one with labrun PROTOCOL.yaml")
    for key, kind in (("protocol", dict), ("rig", dict), ("seed", int)):
        if not isinstance(m.get(key), kind) or isinstance(m.get(key), bool) or \
                (kind is dict and not isinstance(m[key].get("path"), str)):
            raise InputError(f"{folder.path / 'manifest.json'}: damaged manifest (no {key}); the run cannot be "
                             "resumed: start a new one")
    started = next((e for e in folder.events() if e.get("event") == "run_start"), None)
    if started is not None and started.get("seed") != m["seed"]:
        raise InputError(f"{folder.path / 'manifest.json'}: seed {m['seed']!r} is not the seed {started.get('seed')!r} "
                         "the run started with (journal.jsonl); put it back, or start a new run")
    protocol = load_protocol(m["protocol"]["path"])
    if protocol.sha256 != m["protocol"]["sha256"] and not force:
        raise InputError(f"{protocol.path}: the protocol changed since the run started; "
                         "resume with --force to continue with the new file, or start a new run")
    rig = load_rig(m["rig"]["path"])
    if not force and rig.text != m["rig"]["text"]:
        raise InputError(f"{rig.path}: the rig file changed since the run started; resume with --force to accept it")
    folder.append("resume", pid=os.getpid())
    return continue_run(folder, protocol, rig, int(m["seed"]), assume_yes, console, lenient=force)
