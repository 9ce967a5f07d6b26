"""Run folders (docs/contracts.md §4.3): manifest, an fsynced journal, a tidy trials.csv, raw samples.

Everything a trial records is on disk before the next one starts: the journal line is flushed and
fsynced, and trials.csv is replaced atomically, so a crash loses at most the trial in progress.
"""

from __future__ import annotations

import csv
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
TEMP_PREFIX = ".tmp-"         # write_atomic's temporary files; one left behind is a kill mid-write


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_atomic(path: Path, data: bytes) -> None:
    """Write to a temporary file beside `path`, fsync, then rename over it (mode as the umask says)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f"{TEMP_PREFIX}{path.name}.")
    try:
        os.fchmod(fd, 0o666 & ~_umask())             # mkstemp makes 0600 whatever the umask
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def _end_of_last_line(fh, size: int, chunk: int = 65536) -> int:
    """Offset just past the file's last newline (0 if none): where its last whole line ends."""
    end = size
    while end > 0:
        start = max(end - chunk, 0)
        fh.seek(start)
        block = fh.read(end - start)
        if end == size and block.endswith(b"\n"):
            return size
        cut = block.rfind(b"\n")
        if cut >= 0:
            return start + cut + 1
        end = start
    return 0


def journal_entries(raw: bytes) -> Iterator[tuple[int, dict | None, str | None]]:
    """The journal's lines in order as (line number, event, None), or (line number, None, why) for a line that is
    not a JSON event object. Blank lines and a torn last line (no newline: a crash mid-write) are left out."""
    lines = raw.split(b"\n")
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            event = json.loads(line.decode("utf-8"))
            if not isinstance(event, dict) or not isinstance(event.get("event"), str):
                raise ValueError("not an event object")
        except (UnicodeDecodeError, ValueError, RecursionError) as exc:
            if number < len(lines):
                yield number, None, f"{type(exc).__name__}: {exc}"
            continue
        yield number, event, None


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
        give = "give a run folder, e.g. results/pull_cone/<YYYYmmdd-HHMMSS-id>/"
        if not p.exists():
            raise InputError(f"{p}: does not exist; {give}")
        if not p.is_dir():
            raise InputError(f"{p}: is a file, not a run folder; {give}")
        if not (p / MANIFEST).is_file():
            raise InputError(f"{p}: not a run folder (no {MANIFEST}); give results/<protocol>/<run>/")
        return cls(p)

    def remove_stale_temps(self) -> int:
        """Delete temporary files a killed writer left (call only while holding the run's lock)."""
        stale = [*self.path.glob(f"{TEMP_PREFIX}*"), *(self.path / SAMPLES).glob(f"{TEMP_PREFIX}*")]
        for p in stale:
            p.unlink(missing_ok=True)
        return len(stale)

    # manifest ---------------------------------------------------------------
    def read_manifest(self) -> dict:
        try:
            manifest = json.loads((self.path / MANIFEST).read_bytes().decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as exc:
            raise InputError(f"{self.path / MANIFEST}: damaged manifest ({type(exc).__name__}: {exc}); "
                             "restore it from a backup, or start a new run") from None
        if not isinstance(manifest, dict):
            raise InputError(f"{self.path / MANIFEST}: damaged manifest (not a JSON object); restore it from a "
                             "backup, or start a new run")
        return manifest

    def write_manifest(self, manifest: dict) -> None:
        write_atomic(self.path / MANIFEST, json.dumps(manifest, indent=1, default=str).encode())

    def update_manifest(self, **changes) -> dict:
        m = self.read_manifest()
        m.update(changes)
        self.write_manifest(m)
        return m

    # journal ----------------------------------------------------------------
    def append(self, event: str, **fields) -> None:
        """One JSON line per event, on disk before this returns.

        A torn last line (a writer killed mid-line: never completed, never fsynced) is cut off first, so the
        new event starts on a line of its own and the journal stays a list of whole events.
        """
        line = json.dumps({"event": event, "time": time.time(), **fields}, default=str)
        with open(self.path / JOURNAL, "a+b") as fh:
            size = fh.seek(0, os.SEEK_END)
            whole = _end_of_last_line(fh, size)
            if whole < size:
                fh.truncate(whole)
            fh.write(line.encode() + b"\n")
            fh.flush()
            os.fsync(fh.fileno())

    def has_journal(self) -> bool:
        return (self.path / JOURNAL).is_file()

    def events(self, lenient: bool = False) -> Iterator[dict]:
        """Journal events in order. A torn last line (a crash mid-write) is skipped; any other line that is
        not a JSON object is an InputError naming it, unless lenient (then it is skipped too)."""
        p = self.path / JOURNAL
        if not p.exists():
            return
        for number, event, why in journal_entries(p.read_bytes()):
            if event is None:
                if lenient:
                    continue
                raise InputError(f"{p}:{number}: damaged journal line ({why}); "
                                 "labrun resume --force continues from the readable lines")
            yield event

    def finished_rows_all(self, lenient: bool = False) -> dict[int, list[dict]]:
        """Rows of every trial that ended (ok or failed), keyed by trial number; the last word wins.

        An aborted trial, or one cut off by a crash (a trial_start with no trial_end), is not finished.
        A trial_end without a trial number or a row is damage (InputError, or skipped when lenient).
        """
        rows: dict[int, list[dict]] = {}
        for ev in self.events(lenient):
            if ev.get("event") != "trial_end":
                continue
            trial, row, more = ev.get("trial"), ev.get("row"), ev.get("rows")
            if isinstance(trial, bool) or not isinstance(trial, int) or not isinstance(row, dict) or \
                    not (more is None or (isinstance(more, list) and all(isinstance(r, dict) for r in more))):
                if lenient:
                    continue
                raise InputError(f"{self.path / JOURNAL}: a trial_end event without a trial number and its row "
                                 f"(trial {trial!r}); labrun resume --force continues from the readable events")
            if row.get("status") in ("ok", "failed"):
                rows[trial] = more or [row]
            else:
                rows.pop(trial, None)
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

    def append_trials(self, rows: list[dict]) -> bool:
        """Append one trial's rows to trials.csv as whole, fsynced lines, in its header's columns.

        False (nothing written) when there is no trials.csv yet or a row has a column its header lacks:
        then the caller rewrites the table whole. Appending keeps a trial's cost independent of the run's
        length; a run that ends rewrites the table sorted by trial.
        """
        path = self.path / TRIALS
        try:
            with open(path, encoding="utf-8") as fh:
                header = next(csv.reader([fh.readline()]), [])
        except FileNotFoundError:
            return False
        if not header or any(key not in header for row in rows for key in row):
            return False
        frame = pd.DataFrame(rows).reindex(columns=header)
        with open(path, "ab") as fh:
            fh.write(frame.to_csv(index=False, header=False).encode())
            fh.flush()
            os.fsync(fh.fileno())
        return True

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
