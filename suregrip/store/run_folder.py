"""Run folders (docs/contracts.md §4.3): manifest, an fsynced journal, a tidy trials.csv, raw samples.

Everything a trial records is on disk before the next one starts: the journal line is flushed and
fsynced, and trials.csv is replaced atomically, so a crash loses at most the trial in progress.
"""

from __future__ import annotations

import json
import os
import secrets
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from suregrip.errors import InputError

MANIFEST = "manifest.json"
JOURNAL = "journal.jsonl"
TRIALS = "trials.csv"
SAMPLES = "samples"


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_atomic(path: Path, data: bytes) -> None:
    """Write to a temporary file beside `path`, fsync, then rename over it."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


@dataclass
class RunFolder:
    path: Path

    @classmethod
    def create(cls, results_dir: Path, protocol_name: str) -> RunFolder:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        path = Path(results_dir) / protocol_name / f"{stamp}-{secrets.token_hex(3)}"
        (path / SAMPLES).mkdir(parents=True)
        return cls(path)

    @classmethod
    def open(cls, path: str | Path) -> RunFolder:
        p = Path(path)
        if not (p / MANIFEST).is_file():
            raise InputError(f"{p}: not a run folder (no {MANIFEST}); give results/<protocol>/<run>/")
        return cls(p)

    # manifest ---------------------------------------------------------------
    def read_manifest(self) -> dict:
        try:
            return json.loads((self.path / MANIFEST).read_text())
        except json.JSONDecodeError as exc:
            raise InputError(f"{self.path / MANIFEST}: damaged manifest ({exc})") from None

    def write_manifest(self, manifest: dict) -> None:
        write_atomic(self.path / MANIFEST, json.dumps(manifest, indent=1, default=str).encode())

    def update_manifest(self, **changes) -> dict:
        m = self.read_manifest()
        m.update(changes)
        self.write_manifest(m)
        return m

    # journal ----------------------------------------------------------------
    def append(self, event: str, **fields) -> None:
        """One JSON line per event, on disk before this returns."""
        line = json.dumps({"event": event, "time": time.time(), **fields}, default=str)
        with open(self.path / JOURNAL, "a", encoding="utf-8") as fh:
            fh.write(line + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def events(self) -> Iterator[dict]:
        """Journal events; a torn last line (a crash mid-write) is skipped."""
        p = self.path / JOURNAL
        if not p.exists():
            return
        with open(p, encoding="utf-8") as fh:
            for line in fh:
                line = line.strip()
                if not line:
                    continue
                try:
                    yield json.loads(line)
                except json.JSONDecodeError:
                    continue

    def finished_rows_all(self) -> dict[int, list[dict]]:
        """Rows of every trial that ended (ok or failed), keyed by trial number; the last word wins.

        An aborted trial, or one cut off by a crash (a trial_start with no trial_end), is not finished.
        """
        rows: dict[int, list[dict]] = {}
        for ev in self.events():
            if ev.get("event") != "trial_end":
                continue
            status = ev.get("row", {}).get("status")
            if status in ("ok", "failed"):
                rows[int(ev["trial"])] = ev.get("rows") or [ev["row"]]
            else:
                rows.pop(int(ev["trial"]), None)
        return rows

    # tables -----------------------------------------------------------------
    def write_trials(self, rows: list[dict], columns: list[str]) -> None:
        df = pd.DataFrame(rows)
        for c in columns:
            if c not in df.columns:
                df[c] = pd.NA
        df = df[columns + [c for c in df.columns if c not in columns]]
        if "trial" in df.columns and len(df):
            df = df.sort_values("trial", kind="stable")
        write_atomic(self.path / TRIALS, df.to_csv(index=False).encode())

    def read_trials(self) -> pd.DataFrame:
        return pd.read_csv(self.path / TRIALS)

    def sample_path(self, trial: int, name: str, suffix: str) -> Path:
        return self.path / SAMPLES / f"trial{trial:04d}_{name}{suffix}"

    def write_samples(self, trial: int, name: str, frame: pd.DataFrame) -> Path:
        """A raw stream as Parquet, atomically."""
        import io

        buf = io.BytesIO()
        frame.to_parquet(buf, index=False)
        p = self.sample_path(trial, name, ".parquet")
        write_atomic(p, buf.getvalue())
        return p
