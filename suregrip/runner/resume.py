"""`labrun resume`: continue a run as its only writer, after checking that its files still describe it.

A run is continued only when its manifest, journal, protocol and rig agree with how it started; the trials
that ended are never run again, except failed ones with `--retry-failed` (the journal keeps the failed
attempts: a retried trial's new `trial_end` is the last word).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from suregrip.errors import InputError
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
    check_resume_operator(folder, protocol, int(m["seed"]), options)     # before the journal hears of a resume
    folder.append("resume", pid=os.getpid(), retry_failed=options.retry_failed)
    return continue_run(folder, protocol, rig, int(m["seed"]), options, resuming=True)
