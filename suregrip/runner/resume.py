"""`labrun resume`: continue a run as its only writer, after checking that its files still describe it.

A run is continued only when its manifest, journal, protocol and rig agree with how it started; the trials
that ended are never run again, except failed ones with `--retry-failed` (the journal keeps the failed
attempts: a retried trial's new `trial_end` is the last word).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import yaml

from suregrip.errors import InputError
from suregrip.protocol.design import expand
from suregrip.protocol.schema import same_level
from suregrip.runner.run import RunOptions, RunResult, _storage_errors, check_resume_operator, continue_run
from suregrip.store.run_folder import RunFolder
from suregrip.store.run_lock import RunLock


def resume_run(path: str | Path, options: RunOptions, force: bool = False) -> RunResult:
    """Continue a run as its only writer (RunLock): a run still going, or a second resume, is refused."""
    folder = RunFolder.open(path)
    with RunLock(folder.path), _storage_errors(folder):
        folder.remove_stale_temps()
        return _resume_locked(folder, dataclasses.replace(options, lenient=force), force)


def _failed_trials(folder: RunFolder, lenient: bool) -> int:
    return sum(rows[0].get("status") == "failed" for rows in folder.finished_rows_all(lenient).values())


def _shown(values: dict, rep: object) -> str:
    return ", ".join(f"{k}={v}" for k, v in values.items()) + f" (rep {rep})"


def _check_design_kept(folder: RunFolder, manifest: dict, protocol, seed: int, lenient: bool) -> None:
    """An edited protocol is accepted (--force) only when every trial that ended keeps its number, repetition,
    factor levels and fixed values in the new design: else the journal's trials would stand for conditions
    they never ran, and the design's cells would be run too often or never."""
    model = protocol.model
    trials = {t.trial: t for t in expand(model, seed)}
    finished = folder.finished_rows_all(lenient)
    if not finished:
        return
    started: dict[int, dict] = {}
    for ev in folder.events(lenient):
        if ev.get("event") == "trial_start" and isinstance(ev.get("factors"), dict):
            started[ev.get("trial")] = ev
    try:
        old = yaml.safe_load(manifest["protocol"].get("text") or "")
    except yaml.YAMLError:
        old = None
    old_fixed = old.get("fixed") if isinstance(old, dict) and isinstance(old.get("fixed"), dict) else None
    fix = ("put back its factors, fixed values, repetitions and order, or start a new run with the edited "
           "protocol")
    where = f"{protocol.path}: the edited protocol"
    if old_fixed is not None:
        for name in sorted(set(old_fixed) | set(model.fixed)):
            was, now = old_fixed.get(name, "(none)"), model.fixed.get(name, "(none)")
            if name not in old_fixed or name not in model.fixed or not same_level(was, now):
                raise InputError(f"{where} changes the fixed value {name} from {was} to {now}, but "
                                 f"{len(finished)} trial(s) already ran with {was}; {fix}")
    for number in sorted(finished):
        if number not in trials:
            raise InputError(f"{where} has {len(trials)} trials, but trial {number} already ran "
                             f"(the run's trials keep their numbers); {fix}")
        row = finished[number][0]
        ev = started.get(number, {})
        factors = ev.get("factors") if isinstance(ev.get("factors"), dict) else \
            {k: row.get(k) for k in model.factors}
        rep = ev.get("rep", row.get("rep"))
        new = trials[number]
        if set(factors) != set(new.factors) or not same_level(rep, new.rep) or \
                not all(same_level(factors[k], new.factors[k]) for k in new.factors):
            raise InputError(f"{where} would make trial {number} {_shown(new.factors, new.rep)}, but it already "
                             f"ran as {_shown(factors, rep)}; --force goes on only with a design that keeps every "
                             f"finished trial as it ran: {fix}")


def _record_changed_files(folder: RunFolder, manifest: dict, protocol, rig) -> None:
    """The manifest names the protocol and rig text the rest of the run follows (report and derive read the
    design, analysis inputs and trial count from it); the resume event in the journal keeps the old text."""
    from suregrip.runner.run import _calibration_note

    model = protocol.model
    kind = model.procedure.kind
    proto = {**manifest["protocol"], "name": model.name, "title": model.title, "sha256": protocol.sha256,
             "text": protocol.text}
    folder.update_manifest(protocol=proto, rig={**manifest["rig"], "name": rig.model.name, "text": rig.text},
                           gripper=rig.gripper.model_dump(mode="json"),
                           n_trials=model.n_trials(),
                           calibration_note=_calibration_note(model, rig.model.simulated_roles(kind, model.procedure)))


def _resume_locked(folder: RunFolder, options: RunOptions, force: bool) -> RunResult:
    from suregrip.protocol.loading import load_protocol, load_rig

    m = folder.read_manifest()
    if m.get("imported_from") is not None:
        raise InputError(f"{folder.path}: an imported run (labrun import) cannot be resumed; run labrun import again")
    if not folder.has_journal() and (folder.path / "trials.csv").is_file():
        raise InputError(f"{folder.path / 'journal.jsonl'}: missing while trials.csv holds trials; resuming would "
                         "run them again: restore the journal, or start a new run")
    if m.get("status") == "complete":
        failed = _failed_trials(folder, force)
        if not failed:
            raise InputError(f"{folder.path}: this run is already complete; start a new one with labrun PROTOCOL.yaml")
        if not options.retry_failed:
            raise InputError(f"{folder.path}: this run is complete but {failed} trial(s) failed; redo them with "
                             f"labrun resume {folder.path} --retry-failed")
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
    if protocol.sha256 != m["protocol"]["sha256"]:
        _check_design_kept(folder, m, protocol, int(m["seed"]), options.lenient)
    check_resume_operator(folder, protocol, int(m["seed"]), options)     # before the journal hears of a resume
    changed = {}
    if protocol.sha256 != m["protocol"]["sha256"]:
        changed["protocol_was"] = {k: m["protocol"].get(k) for k in ("sha256", "text")}
    if rig.text != m["rig"]["text"]:
        changed["rig_was"] = {"text": m["rig"]["text"], "gripper": m.get("gripper")}
    folder.append("resume", pid=os.getpid(), retry_failed=options.retry_failed, **changed)
    if changed:      # the manifest describes the files the run goes on with; the journal keeps what they were
        _record_changed_files(folder, m, protocol, rig)
    return continue_run(folder, protocol, rig, int(m["seed"]), options, resuming=True)
