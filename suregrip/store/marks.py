"""Notes and exclusions on a run or one of its trials, appended to the run's journal (never rewriting data).

`labrun note` and `labrun exclude` write these; store.reading.journal_marks reads them back, and the
analysis leaves excluded trials and runs out of every table, listing each with its reason.
"""

from __future__ import annotations

import getpass
from pathlib import Path

import pandas as pd

from suregrip.errors import InputError
from suregrip.store.run_folder import TRIALS, RunFolder


def _check_trial(folder: RunFolder, trial: int | None) -> None:
    if trial is None:
        return
    path = folder.path / TRIALS
    if not path.is_file():
        raise InputError(f"{folder.path}: no {TRIALS} yet, so no trial {trial} to mark")
    try:
        known = set(pd.read_csv(path, usecols=["trial"])["trial"].dropna().astype(int))
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"{path}: cannot read its trial column ({str(exc).splitlines()[0]})") from None
    if trial not in known:
        span = f"{min(known)}..{max(known)}" if known else "none"
        raise InputError(f"{folder.path}: no trial {trial} in {TRIALS} (trials {span})")


def _who() -> str:
    try:
        return getpass.getuser()
    except (KeyError, OSError):
        return "unknown"


def add_note(run: str | Path, text: str, trial: int | None = None) -> dict:
    """A note on the run (or one trial); shown in the catalogue and the report."""
    folder = RunFolder.open(run)
    if not text.strip():
        raise InputError("the note is empty; give its text, e.g. labrun note RUN \"gauge re-zeroed\"")
    _check_trial(folder, trial)
    event = {"trial": trial, "text": text.strip(), "by": _who()}
    folder.append("note", **event)
    return event


def add_exclusion(run: str | Path, reason: str, trial: int | None = None, include: bool = False) -> dict:
    """Leave a trial (or, without one, the whole run) out of report and derive; `include` takes it back."""
    folder = RunFolder.open(run)
    if not include and not reason.strip():
        raise InputError("--reason is empty; say why the trial is left out (it is printed beside it)")
    _check_trial(folder, trial)
    event = {"trial": trial, "reason": reason.strip() or "included again", "by": _who()}
    folder.append("include" if include else "exclude", **event)
    return event
