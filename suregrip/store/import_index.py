"""The index CSV of `labrun import`: which recorded file holds which case and repetition, and file hashes.

Mistakes in the index are the index's (one InputError naming its line), checked before any trial is read;
the hashes let the manifest say exactly which files the run came from.
"""

from __future__ import annotations

import csv
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from suregrip.errors import InputError


@dataclass(frozen=True)
class IndexRow:
    """One line of an import index: which file holds which case (and repetition)."""

    line: int
    file: str                  # as written in the index
    path: Path                 # resolved against the index's folder
    case: str
    rep: int
    extra: dict[str, str]


INDEX_COLUMNS = ("file", "case", "rep")
#: columns of trials.csv an index may not set (they are the import's to fill)
RESERVED = ("trial", "status", "error", "gripper", "W_min", "W_max", "source_sha256")


def read_index(path: Path, cases: Sequence[str]) -> list[IndexRow]:
    """The index CSV: `file` (relative to the index), `case` (one of `cases`), optional `rep`; extra columns are
    carried along. A file the index names must exist: that is the index's mistake, not the trial's."""
    label = str(path)
    if not path.is_file():
        raise InputError(f"{label}: index file not found" if not path.exists() else f"{label}: is a folder, "
                         "not an index CSV")
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{label}: cannot read the index ({exc})") from None
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise InputError(f"{label}: empty index; give a header line 'file,case[,rep]' and one line per trial")
    header = [c.strip() for c in rows[0]]
    for need in ("file", "case"):
        if need not in header:
            raise InputError(f"{label}:1: no column {need!r} (columns: {', '.join(header) or 'none'}); "
                             "the index needs file,case[,rep]")
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup or "" in header:
        raise InputError(f"{label}:1: column {(dup or [''])[0]!r} is {'repeated' if dup else 'unnamed'} in the header")
    clash = [c for c in header if c in RESERVED]
    if clash:
        raise InputError(f"{label}:1: column {clash[0]!r} is filled by the import; rename it")
    if len(rows) < 2:
        raise InputError(f"{label}: no trials listed (one line per recorded trial below the header)")
    out: list[IndexRow] = []
    counts: dict[str, int] = {}
    seen: dict[tuple[str, int], int] = {}
    base = path.parent
    for n, raw in enumerate(rows[1:], start=2):
        if len(raw) > len(header):
            raise InputError(f"{label}:{n}: {len(raw)} values for {len(header)} columns")
        cells = dict(zip(header, [c.strip() for c in raw] + [""] * (len(header) - len(raw)), strict=True))
        name, case = cells["file"], cells["case"]
        if not name:
            raise InputError(f"{label}:{n}: file: empty; name the trial file (relative to the index)")
        if case not in cases:
            raise InputError(f"{label}:{n}: case: {case!r} is not one of {', '.join(cases)}")
        target = base / name
        if not target.exists():
            raise InputError(f"{label}:{n}: file: {name!r} not found (paths are relative to the index's folder "
                             f"{str(base.absolute())!r})")
        counts[case] = counts.get(case, 0) + 1
        rep_text = cells.get("rep", "")
        if rep_text:
            try:
                rep = int(rep_text)
            except ValueError:
                rep = 0
            if rep < 1 or str(rep) != rep_text.lstrip("+"):
                raise InputError(f"{label}:{n}: rep: {rep_text!r} is not a whole number from 1")
        else:
            rep = counts[case]
        if (case, rep) in seen:
            raise InputError(f"{label}:{n}: rep: {case} rep {rep} is already on line {seen[case, rep]}")
        seen[case, rep] = n
        extra = {k: v for k, v in cells.items() if k not in INDEX_COLUMNS}
        out.append(IndexRow(n, name, target, case, rep, extra))
    return out


def sha256_of(path: Path) -> str:
    """sha256 of a file; of a folder (a ROS 2 bag), over each file's relative name and content in sorted order."""
    h = hashlib.sha256()
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    for f in files:
        if f is not path:
            h.update(f.relative_to(path).as_posix().encode() + b"\0")
        with open(f, "rb") as fh:
            for chunk in iter(lambda fh=fh: fh.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()
