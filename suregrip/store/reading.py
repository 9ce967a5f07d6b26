"""Reading run folders back for analysis: every folder found is returned or reported, none skipped silently."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from suregrip.errors import InputError
from suregrip.store.folders import find_run_folders, rig_text_names_peer
from suregrip.store.record import RunData
from suregrip.store.run_folder import JOURNAL, MANIFEST, SAMPLES, TRIALS, journal_entries

#: columns read as text whatever they hold, so "3" stays the finger set "3" and "L" is never a boolean
TEXT_COLUMNS = ("status", "error", "surface", "fingers", "sample", "case", "gripper", "side")
BAD_STATUS = ("failed", "aborted")


def _read_manifest(folder: Path) -> dict:
    try:
        m = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{folder / MANIFEST}: cannot read the manifest ({exc})") from None
    if not isinstance(m, dict):
        raise InputError(f"{folder / MANIFEST}: the manifest is not a JSON object")
    return m


def _read_trials(folder: Path, messages: list[str]) -> pd.DataFrame:
    path = folder / TRIALS
    if not path.is_file():
        messages.append(f"{folder}: has {MANIFEST} but no {TRIALS} (no trial finished yet?); left out")
        return pd.DataFrame()
    try:
        head = pd.read_csv(path, nrows=0)
        dtypes = {c: "string" for c in TEXT_COLUMNS if c in head.columns}
        df = pd.read_csv(path, dtype=dtypes, keep_default_na=True)
    except pd.errors.EmptyDataError:
        messages.append(f"{path}: empty file, no trials; left out")
        return pd.DataFrame()
    except (pd.errors.ParserError, UnicodeDecodeError, OSError) as exc:
        raise InputError(f"{path}: cannot read the table ({str(exc).splitlines()[0]})") from None
    for c in dtypes:
        df[c] = df[c].astype(object).where(df[c].notna(), None)
    return df


def _count_failed(df: pd.DataFrame) -> int:
    """Trials (not rows: detect and slope write several rows per trial) that failed or were aborted."""
    if df.empty or "status" not in df.columns:
        return 0
    bad = df[df["status"].isin(BAD_STATUS)]
    return int(bad["trial"].nunique()) if "trial" in bad.columns else len(bad)


def _is_peer(manifest: dict) -> bool:
    if manifest.get("source") == "peer":
        return True
    rig = manifest.get("rig")
    text = rig.get("text") if isinstance(rig, dict) else None
    if not isinstance(text, str):
        return False
    return rig_text_names_peer(text)


def _journal_events(folder: Path, messages: list[str]) -> tuple[list[dict], bool]:
    """The journal's whole events, each damaged line named once in `messages` and skipped (a report shows the
    rest and says what it could not read; resume is the place that refuses a journal it cannot trust)."""
    path = folder / JOURNAL
    if not path.is_file():
        return [], False
    try:
        raw = path.read_bytes()
    except OSError as exc:
        messages.append(f"{path}: cannot be read ({exc.strerror or exc}); notes, exclusions and the trial record "
                        f"in it are ignored")
        return [], True
    events, bad = [], []
    for number, ev, _ in journal_entries(raw):
        if ev is None:
            bad.append(number)
        else:
            events.append(ev)
    if bad:
        more = f" and {len(bad) - 1} more" if len(bad) > 1 else ""
        messages.append(f"{path}:{bad[0]}{more}: damaged journal line(s), not JSON events; left out of the report "
                        f"(labrun resume refuses this journal, --force continues from the readable lines)")
    return events, True


def _trial_number(value: object) -> int | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return None


def journal_marks(folder: Path, messages: list[str] | None = None,
                  events: list[dict] | None = None) -> tuple[dict[int, str], str | None, list[dict]]:
    """Exclusions (per trial and of the whole run) and notes from the journal (labrun exclude / labrun note);
    the last word on a trial wins, and an `include` event takes an exclusion back."""
    messages = [] if messages is None else messages
    if events is None:
        events, _ = _journal_events(folder, messages)
    trials: dict[int, str] = {}
    whole: str | None = None
    notes: list[dict] = []
    for ev in events:
        kind = ev.get("event")
        raw = ev.get("trial")
        trial = _trial_number(raw)
        if kind in ("note", "exclude", "include") and raw is not None and trial is None:
            messages.append(f"{folder / JOURNAL}: a {kind} event with trial {str(raw)[:40]!r}, not a trial number; "
                            f"ignored")
            continue
        if kind == "note":
            notes.append({"trial": trial, "text": str(ev.get("text", "")), "time": ev.get("time")})
        elif kind in ("exclude", "include"):
            reason = str(ev.get("reason") or "no reason given")
            if trial is None:
                whole = reason if kind == "exclude" else None
            elif kind == "exclude":
                trials[trial] = reason
            else:
                trials.pop(trial, None)
    return trials, whole, notes


def _journal_trials(events: list[dict]) -> set[int]:
    """Trials whose last trial_end in the journal says ok or failed (the record trials.csv is made from)."""
    done: dict[int, bool] = {}
    for ev in events:
        if ev.get("event") != "trial_end":
            continue
        trial, row = _trial_number(ev.get("trial")), ev.get("row")
        if trial is None or not isinstance(row, dict):
            continue
        done[trial] = row.get("status") in ("ok", "failed")
    return {t for t, ok in done.items() if ok}


def _check_against_journal(folder: Path, trials: pd.DataFrame, events: list[dict], messages: list[str]) -> None:
    """trials.csv is made from the journal: trials one has and the other lacks mean a crash or damage."""
    if trials.empty or "trial" not in trials.columns:
        return
    in_table = set(pd.to_numeric(trials["trial"], errors="coerce").dropna().astype(int))
    in_journal = _journal_trials(events)
    extra = sorted(in_table - in_journal)
    lacking = sorted(in_journal - in_table)
    if extra:
        messages.append(f"{folder}: {TRIALS} holds {len(extra)} trial(s) ({_span(extra)}) that {JOURNAL} does not "
                        f"record as finished (journal cut or damaged?); they are reported as the table has them")
    if lacking:
        messages.append(f"{folder}: {JOURNAL} records {len(lacking)} finished trial(s) ({_span(lacking)}) that "
                        f"{TRIALS} lacks (a crash between the two; labrun resume rewrites the table)")


def _span(numbers: list[int]) -> str:
    shown = ", ".join(str(n) for n in numbers[:6])
    return shown + (", …" if len(numbers) > 6 else "")


def read_run(folder: Path) -> RunData:
    """One run folder; InputError for what cannot be read at all, messages for what is merely missing."""
    manifest = _read_manifest(folder)
    messages: list[str] = []
    procedure = manifest.get("procedure")
    if not isinstance(procedure, str) or not procedure:
        raise InputError(f"{folder / MANIFEST}: no 'procedure' (pull, detect, slope, evaluate, grip_state or map); "
                         f"restore the manifest from a backup, or leave the run out")
    trials = _read_trials(folder, messages)
    protocol = manifest.get("protocol") or {}
    name = protocol.get("name") if isinstance(protocol, dict) else None
    source = manifest.get("source") or "measured"
    samples = folder / SAMPLES
    events, has_journal = _journal_events(folder, messages)
    if has_journal:
        _check_against_journal(folder, trials, events, messages)
    elif source != "published" and not trials.empty:
        messages.append(f"{folder}: no {JOURNAL} beside {TRIALS}: the record of what ran is gone; the table is "
                        f"reported as it is")
    excluded_trials, excluded, notes = journal_marks(folder, messages, events)
    return RunData(
        path=folder, manifest=manifest, trials=trials, procedure=procedure,
        protocol=str(name or folder.parent.name), simulated=bool(manifest.get("simulated", False)),
        source=str(source), n_failed=_count_failed(trials),
        samples_dir=samples if samples.is_dir() else None, messages=messages,
        excluded_trials=excluded_trials, excluded=excluded, notes=notes, peer=_is_peer(manifest),
    )


def load_runs(paths: list[Path]) -> list[RunData]:
    """Every run folder given or found below the paths given (each at most once), in path order."""
    folders: list[Path] = []
    seen: set[Path] = set()
    for raw in paths:
        p = Path(raw)
        if not p.exists():
            raise InputError(f"{p}: no such file or folder; give run folders or a folder of them (e.g. results/)")
        if not p.is_dir():
            raise InputError(f"{p}: not a folder; give a run folder (with {MANIFEST}) or a folder of them")
        found = find_run_folders(p)
        if not found:
            raise InputError(f"{p}: no run folders (no {MANIFEST}) in it or below it")
        for f in found:
            if f.resolve() not in seen:
                seen.add(f.resolve())
                folders.append(f)
    return [read_run(f) for f in folders]
