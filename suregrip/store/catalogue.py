"""The run catalogue: every run folder's manifest, trials, journal marks and samples as DuckDB views.

DuckDB (embedded, no server) reads the files where they lie: manifest.json with read_json, trials.csv
with read_csv, the journal with read_json (newline-delimited), samples/*.parquet with read_parquet.
The views, for `labrun runs --sql` (docs/contracts.md):

- runs(run, path, protocol, procedure, rig, source, simulated, status, trials_ok, trials_failed,
  trials_excluded, start, "end", operator, seed, notes): one row per run folder, `source` being
  measured | peer | simulated | published, or unknown with status 'manifest unreadable' (a damaged
  manifest.json: nothing says where its data came from).
- manifests(run, path, manifest): the whole manifest as JSON (json_extract_string(manifest, '$.rig.name')).
- trials(run, <every trials.csv column as text>): every row of every trials.csv; cast with TRY_CAST.
- journal_marks(run, event, trial, text, reason, time): the notes and exclusions of labrun note / exclude.
- samples(run, file, trial, <columns>): the Parquet samples, created only when a query names it.
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

import duckdb

from suregrip.errors import InputError
from suregrip.store.folders import MANIFEST, PEER_LINE_PATTERN, find_run_folders

JOURNAL, TRIALS, SAMPLES = "journal.jsonl", "trials.csv", "samples"   # as in run_folder.py (which needs pandas)

COLUMNS = ("run", "protocol", "procedure", "rig", "source", "status", "trials_ok", "trials_failed",
           "trials_excluded", "start", "operator", "notes")
FILTERS = ("protocol", "operator", "rig", "status", "source")
#: the values of the runs view's `status` (the manifest's, contracts §4.3) and `source` columns; a run whose
#: manifest cannot be read is 'manifest unreadable' and 'unknown'
STATUSES = ("starting", "running", "complete", "aborted", "stopped", "failed_to_start", "manifest unreadable")
SOURCES = ("measured", "peer", "simulated", "published", "unknown")


def _list(paths: list[Path]) -> str:
    """A SQL list literal of file names (quotes doubled: any path is safe)."""
    return "[" + ", ".join("'" + str(p).replace("'", "''") + "'" for p in paths) + "]"


def _run_id(expr: str, name: str) -> str:
    """SQL: the run id '<protocol folder>/<run folder>' from the file name in `expr`."""
    return f"regexp_extract({expr}, '([^/]+/[^/]+)/{re.escape(name)}$', 1)"


@dataclass
class Catalogue:
    """A DuckDB connection with the catalogue's views over the run folders found under `roots`."""

    con: duckdb.DuckDBPyConnection
    folders: list[Path]

    def close(self) -> None:
        self.con.close()


def _peer_sql(text_expr: str) -> str:
    """SQL of store.folders.rig_text_names_peer (RE2 reads the same pattern)."""
    literal = ("(?m)" + PEER_LINE_PATTERN).replace("'", "''")
    return f"regexp_matches(coalesce({text_expr}, ''), '{literal}')"


def _size(path: str) -> int:
    try:
        return os.stat(path).st_size
    except OSError:
        return 0


def _read(path: str) -> bytes | None:
    try:
        with open(path, "rb") as fh:
            return fh.read()
    except OSError:
        return None


def _manifest_rows(folders: list[Path]) -> tuple[list[str], list[str], list[str | None]]:
    """(run, path, manifest JSON text) per run folder. Read here, not by DuckDB's read_json: opening a thousand
    small files costs DuckDB ~0.2 ms each, Python a tenth of that; a manifest that is not a JSON object is NULL,
    so one damaged run does not hide the others."""
    runs, paths, texts = [], [], []
    for f in folders:
        raw = _read(os.path.join(f, MANIFEST))
        text = None
        if raw is not None:
            try:
                text = raw.decode("utf-8")
                if not isinstance(json.loads(text), dict):
                    text = None
            except (UnicodeDecodeError, ValueError, RecursionError):
                text = None
        runs.append(f"{f.parent.name}/{f.name}")
        paths.append(str(f))
        texts.append(text)
    return runs, paths, texts


def _as_trial(value: object) -> int | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, str) and value.strip().lstrip("-").isdigit():
        return int(value)
    return None


def _mark_rows(folders: list[Path]) -> list[list]:
    """Columns run, event, trial, text, reason, time of every note / exclude / include in the journals. Only
    lines naming such an event are parsed: a real journal is mostly trial_end lines with their rows."""
    cols: list[list] = [[], [], [], [], [], []]
    for f in folders:
        raw = _read(os.path.join(f, JOURNAL))
        if not raw:
            continue
        run = f"{f.parent.name}/{f.name}"
        for line in raw.split(b"\n"):
            if b'"note"' not in line and b'"exclude"' not in line and b'"include"' not in line:
                continue
            try:
                ev = json.loads(line)
            except (UnicodeDecodeError, ValueError, RecursionError):
                continue
            if not isinstance(ev, dict) or ev.get("event") not in ("note", "exclude", "include"):
                continue
            t = ev.get("time")
            values = (run, ev["event"], _as_trial(ev.get("trial")),
                      None if ev.get("text") is None else str(ev.get("text")),
                      None if ev.get("reason") is None else str(ev.get("reason")),
                      float(t) if isinstance(t, int | float) and not isinstance(t, bool) else None)
            for c, v in zip(cols, values, strict=True):
                c.append(v)
    return cols


def _trial_counts(trials: list[Path], groups: dict[str, list[Path]]) -> list[list]:
    """Columns run, trials_ok, trials_failed: distinct trials by status, read with the csv module (the listing
    needs only these two numbers, and DuckDB's read_csv would open and sniff every file once more). Fills
    `groups`: the files by header line, so that the trials view reads each header's files with one read_csv."""
    cols: list[list] = [[], [], []]
    for p in trials:
        raw = _read(str(p))
        if raw is None:
            continue
        text = raw.decode("utf-8", errors="replace")
        groups.setdefault(text.split("\n", 1)[0].strip(), []).append(p)
        reader = csv.reader(io.StringIO(text))
        header = next(reader, [])
        if "trial" not in header or "status" not in header:
            continue
        i_trial, i_status = header.index("trial"), header.index("status")
        ok, bad = set(), set()
        for row in reader:
            if len(row) <= max(i_trial, i_status):
                continue
            status = row[i_status]
            if status == "ok":
                ok.add(row[i_trial])
            elif status in ("failed", "aborted"):
                bad.add(row[i_trial])
        cols[0].append(f"{p.parent.parent.name}/{p.parent.name}")
        cols[1].append(len(ok))
        cols[2].append(len(bad))
    return cols


def open_catalogue(roots: list[Path], with_samples: bool = False) -> Catalogue:
    """Find run folders under `roots` and define the views; InputError if a root is missing or holds none."""
    folders: list[Path] = []
    for root in roots:
        if not Path(root).is_dir():
            raise InputError(f"{root}: no such folder; give folders of run folders (e.g. results/)")
        folders += find_run_folders(Path(root))
    con = duckdb.connect(":memory:")
    con.execute("SET enable_progress_bar = false")
    trials = [f / TRIALS for f in folders if _size(os.path.join(f, TRIALS))]
    # manifests and journal marks are read once into tables (small: one row per run or per mark); the runs view
    # and most queries need them, and a view would read every file again each time it is named
    runs, paths, texts = _manifest_rows(folders)
    con.execute("CREATE TEMP TABLE manifests AS SELECT unnest($1::VARCHAR[]) AS run, unnest($2::VARCHAR[]) AS path, "
                "unnest($3::VARCHAR[])::JSON AS manifest", [runs, paths, texts])
    groups: dict[str, list[Path]] = {}
    counts = _trial_counts(trials, groups)
    if groups:
        # one read_csv per header (union_by_name would sniff every file: 8x slower on 1,000 runs)
        parts = [f"SELECT {_run_id('filename', TRIALS)} AS run, * EXCLUDE (filename) FROM read_csv({_list(files)}, "
                 f"all_varchar = true, filename = true, header = true)" for files in groups.values()]
        con.execute("CREATE VIEW trials AS " + " UNION ALL BY NAME ".join(parts))
    else:
        con.execute("CREATE VIEW trials AS SELECT NULL::VARCHAR AS run, NULL::VARCHAR AS trial, "
                    "NULL::VARCHAR AS status WHERE false")
    con.execute("CREATE TEMP TABLE trial_counts AS SELECT unnest($1::VARCHAR[]) AS run, unnest($2::BIGINT[]) AS "
                "trials_ok, unnest($3::BIGINT[]) AS trials_failed", counts)
    con.execute("CREATE TEMP TABLE journal_marks AS SELECT unnest($1::VARCHAR[]) AS run, unnest($2::VARCHAR[]) AS "
                "event, unnest($3::BIGINT[]) AS trial, unnest($4::VARCHAR[]) AS text, unnest($5::VARCHAR[]) AS "
                "reason, unnest($6::DOUBLE[]) AS time", _mark_rows(folders))
    m = "manifest"
    con.execute(f"""CREATE VIEW runs AS
        WITH t AS (SELECT * FROM trial_counts),
        last_mark AS (
            SELECT run, trial, arg_max(event, time) AS event FROM journal_marks
            WHERE event IN ('exclude', 'include') GROUP BY run, trial),
        marks AS (
            SELECT run, count(*) FILTER (WHERE event = 'exclude' AND trial IS NOT NULL) AS trials_excluded,
                   bool_or(event = 'exclude' AND trial IS NULL) AS excluded
            FROM last_mark GROUP BY run),
        notes AS (SELECT run, string_agg(CASE WHEN trial IS NULL THEN text ELSE 'trial ' || trial || ': ' || text
                                             END, ' | ' ORDER BY time) AS notes
                  FROM journal_marks WHERE event = 'note' GROUP BY run)
        SELECT mf.run, mf.path,
               coalesce(json_extract_string({m}, '$.protocol.name'), split_part(mf.run, '/', 1)) AS protocol,
               json_extract_string({m}, '$.procedure') AS procedure,
               coalesce(json_extract_string({m}, '$.rig.name'), json_extract_string({m}, '$.rig')) AS rig,
               CASE WHEN {m} IS NULL THEN 'unknown'
                    WHEN json_extract_string({m}, '$.source') = 'published' THEN 'published'
                    WHEN coalesce(TRY_CAST(json_extract({m}, '$.simulated') AS BOOLEAN), false) THEN 'simulated'
                    WHEN json_extract_string({m}, '$.source') = 'peer'
                         OR {_peer_sql(f"json_extract_string({m}, '$.rig.text')")} THEN 'peer'
                    ELSE 'measured' END AS source,
               coalesce(TRY_CAST(json_extract({m}, '$.simulated') AS BOOLEAN), false) AS simulated,
               CASE WHEN {m} IS NULL THEN 'manifest unreadable' ELSE json_extract_string({m}, '$.status') END
                   AS status,
               coalesce(t.trials_ok, 0) AS trials_ok, coalesce(t.trials_failed, 0) AS trials_failed,
               coalesce(marks.trials_excluded, 0) AS trials_excluded, coalesce(marks.excluded, false) AS excluded,
               json_extract_string({m}, '$.start') AS start, json_extract_string({m}, '$.end') AS "end",
               json_extract_string({m}, '$.operator') AS operator, json_extract_string({m}, '$.seed') AS seed,
               notes.notes
        FROM manifests mf LEFT JOIN t USING (run) LEFT JOIN marks USING (run) LEFT JOIN notes USING (run)""")
    if with_samples:
        files = [p for f in folders if (f / SAMPLES).is_dir() for p in sorted((f / SAMPLES).glob("*.parquet"))]
        if files:
            con.execute(f"""CREATE VIEW samples AS
                SELECT regexp_extract(filename, '([^/]+/[^/]+)/{SAMPLES}/[^/]+$', 1) AS run,
                       regexp_extract(filename, '[^/]+$', 0) AS file,
                       TRY_CAST(regexp_extract(filename, 'trial(\\d+)_[^/]*$', 1) AS BIGINT) AS trial,
                       * EXCLUDE (filename)
                FROM read_parquet({_list(files)}, union_by_name = true, filename = true)""")
        else:
            con.execute("CREATE VIEW samples AS SELECT NULL::VARCHAR AS run, NULL::VARCHAR AS file, "
                        "NULL::BIGINT AS trial WHERE false")
    return Catalogue(con, folders)


def _since(text: str) -> str:
    try:
        return dt.date.fromisoformat(text).isoformat()
    except ValueError:
        raise InputError(f"--since {text!r}: give a date as YYYY-MM-DD (e.g. 2026-12-01)") from None


def list_runs(cat: Catalogue, since: str | None = None, **filters: str | None) -> list[dict]:
    """The runs (newest first) matching every filter given: exact protocol/operator/rig/status/source, start ≥ since."""
    where, params = [], []
    for key, value in filters.items():
        if key not in FILTERS:
            raise InputError(f"unknown filter {key!r} (known: {', '.join(FILTERS)})")
        if value is not None:
            where.append(f"{key} = ?")
            params.append(value)
    if since is not None:
        where.append("substr(coalesce(start, ''), 1, 10) >= ?")
        params.append(_since(since))
    sql = "SELECT * FROM runs" + (" WHERE " + " AND ".join(where) if where else "") + \
          " ORDER BY start DESC NULLS LAST, run"
    return query(cat, sql, params)


def query(cat: Catalogue, sql: str, params: list | None = None) -> list[dict]:
    """Rows of an SQL query over the views as dicts; a bad query is an InputError with DuckDB's first line."""
    try:
        cur = cat.con.execute(sql, params or [])
        names = [d[0] for d in cur.description] if cur.description else []
        return [dict(zip(names, row, strict=True)) for row in cur.fetchall()]
    except duckdb.Error as exc:
        raise InputError(f"--sql: {str(exc).splitlines()[0]}") from None
