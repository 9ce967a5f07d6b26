"""Reading run folders back for analysis: every folder found is returned or reported, none skipped silently."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd

from suregrip.errors import InputError
from suregrip.store.folders import PEER_PORT_PREFIXES, find_run_folders
from suregrip.store.record import RunData
from suregrip.store.run_folder import MANIFEST, SAMPLES, TRIALS, RunFolder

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
    ports = re.findall(r"^\s*(?:port|host)\s*:\s*['\"]?([^\s'\"#]+)", text, flags=re.M)
    return any(p.startswith(PEER_PORT_PREFIXES) for p in ports)


def journal_marks(folder: Path) -> tuple[dict[int, str], str | None, list[dict]]:
    """Exclusions (per trial and of the whole run) and notes from the journal (labrun exclude / labrun note);
    the last word on a trial wins, and an `include` event takes an exclusion back."""
    trials: dict[int, str] = {}
    whole: str | None = None
    notes: list[dict] = []
    for ev in RunFolder(folder).events():
        kind = ev.get("event")
        trial = ev.get("trial")
        if kind == "note":
            notes.append({"trial": trial, "text": str(ev.get("text", "")), "time": ev.get("time")})
        elif kind in ("exclude", "include"):
            reason = str(ev.get("reason") or "no reason given")
            if trial is None:
                whole = reason if kind == "exclude" else None
            elif kind == "exclude":
                trials[int(trial)] = reason
            else:
                trials.pop(int(trial), None)
    return trials, whole, notes


def read_run(folder: Path) -> RunData:
    """One run folder; InputError for what cannot be read at all, messages for what is merely missing."""
    manifest = _read_manifest(folder)
    messages: list[str] = []
    trials = _read_trials(folder, messages)
    procedure = manifest.get("procedure")
    if not isinstance(procedure, str) or not procedure:
        raise InputError(f"{folder / MANIFEST}: no 'procedure' (pull, detect, slope, evaluate or grip_state)")
    protocol = manifest.get("protocol") or {}
    name = protocol.get("name") if isinstance(protocol, dict) else None
    source = manifest.get("source") or "measured"
    samples = folder / SAMPLES
    excluded_trials, excluded, notes = journal_marks(folder)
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
