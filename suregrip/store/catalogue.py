"""The run catalogue: every run folder's manifest, trials, journal marks and samples as DuckDB views.

DuckDB (embedded, no server) reads the files where they lie: manifest.json with read_json, trials.csv
with read_csv, the journal with read_json (newline-delimited), samples/*.parquet with read_parquet.
The views, for `labrun runs --sql` (docs/contracts.md):

- runs(run, path, protocol, procedure, rig, source, simulated, status, trials_ok, trials_failed,
  trials_excluded, start, "end", operator, seed, notes): one row per run folder, `source` being
  measured | peer | simulated | published.
- manifests(run, path, manifest): the whole manifest as JSON (json_extract_string(manifest, '$.rig.name')).
- trials(run, <every trials.csv column as text>): every row of every trials.csv; cast with TRY_CAST.
- journal_marks(run, event, trial, text, reason, time): the notes and exclusions of labrun note / exclude.
- samples(run, file, trial, <columns>): the Parquet samples, created only when a query names it.
"""

from __future__ import annotations

import datetime as dt
import re
from dataclasses import dataclass
from pathlib import Path

import duckdb

from suregrip.errors import InputError
from suregrip.store.folders import MANIFEST, PEER_PORT_PREFIXES, find_run_folders

JOURNAL, TRIALS, SAMPLES = "journal.jsonl", "trials.csv", "samples"   # as in run_folder.py (which needs pandas)

COLUMNS = ("run", "protocol", "procedure", "rig", "source", "status", "trials_ok", "trials_failed",
           "trials_excluded", "start", "operator", "notes")
FILTERS = ("protocol", "operator", "rig", "status", "source")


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
    alts = "|".join(re.escape(p) for p in PEER_PORT_PREFIXES)
    return f"regexp_matches(coalesce({text_expr}, ''), '(?m)^\\s*(port|host)\\s*:\\s*[''\"]?({alts})')"


def open_catalogue(roots: list[Path], with_samples: bool = False) -> Catalogue:
    """Find run folders under `roots` and define the views; InputError if a root is missing or holds none."""
    folders: list[Path] = []
    for root in roots:
        if not Path(root).is_dir():
            raise InputError(f"{root}: no such folder; give folders of run folders (e.g. results/)")
        folders += find_run_folders(Path(root))
    con = duckdb.connect(":memory:")
    con.execute("SET enable_progress_bar = false")
    manifests = [f / MANIFEST for f in folders]
    trials = [f / TRIALS for f in folders if (f / TRIALS).is_file() and (f / TRIALS).stat().st_size > 0]
    journals = [f / JOURNAL for f in folders if (f / JOURNAL).is_file() and (f / JOURNAL).stat().st_size > 0]
    if manifests:
        con.execute(f"""CREATE VIEW manifests AS
            SELECT {_run_id('filename', MANIFEST)} AS run, regexp_replace(filename, '/{MANIFEST}$', '') AS path,
                   json AS manifest
            FROM read_json_objects({_list(manifests)}, filename = true)""")
    else:
        con.execute("CREATE VIEW manifests AS SELECT NULL::VARCHAR AS run, NULL::VARCHAR AS path, "
                    "NULL::JSON AS manifest WHERE false")
    if trials:
        # one read_csv per header (union_by_name would sniff every file: 8x slower on 1,000 runs)
        groups: dict[str, list[Path]] = {}
        for p in trials:
            with open(p, encoding="utf-8", errors="replace") as fh:
                groups.setdefault(fh.readline().strip(), []).append(p)
        parts = [f"SELECT {_run_id('filename', TRIALS)} AS run, * EXCLUDE (filename) FROM read_csv({_list(files)}, "
                 f"all_varchar = true, filename = true, header = true)" for files in groups.values()]
        con.execute("CREATE VIEW trials AS " + " UNION ALL BY NAME ".join(parts))
    else:
        con.execute("CREATE VIEW trials AS SELECT NULL::VARCHAR AS run, NULL::VARCHAR AS trial, "
                    "NULL::VARCHAR AS status WHERE false")
    if journals:
        con.execute(f"""CREATE VIEW journal_marks AS
            SELECT run, event, TRY_CAST(json_extract_string(json, '$.trial') AS BIGINT) AS trial,
                   json_extract_string(json, '$.text') AS text, json_extract_string(json, '$.reason') AS reason,
                   TRY_CAST(json_extract(json, '$.time') AS DOUBLE) AS time
            FROM (SELECT {_run_id('filename', JOURNAL)} AS run, json, json_extract_string(json, '$.event') AS event
                  FROM read_json_objects({_list(journals)}, format = 'newline_delimited', ignore_errors = true,
                                         filename = true))
            WHERE event IN ('note', 'exclude', 'include')""")
    else:
        con.execute("CREATE VIEW journal_marks AS SELECT NULL::VARCHAR AS run, NULL::VARCHAR AS event, "
                    "NULL::BIGINT AS trial, NULL::VARCHAR AS text, NULL::VARCHAR AS reason, NULL::DOUBLE AS time "
                    "WHERE false")
    m = "manifest"
    con.execute(f"""CREATE VIEW runs AS
        WITH t AS (
            SELECT run, count(DISTINCT trial) FILTER (WHERE status = 'ok') AS trials_ok,
                   count(DISTINCT trial) FILTER (WHERE status IN ('failed', 'aborted')) AS trials_failed
            FROM trials GROUP BY run),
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
               CASE WHEN json_extract_string({m}, '$.source') = 'published' THEN 'published'
                    WHEN coalesce(TRY_CAST(json_extract({m}, '$.simulated') AS BOOLEAN), false) THEN 'simulated'
                    WHEN json_extract_string({m}, '$.source') = 'peer'
                         OR {_peer_sql(f"json_extract_string({m}, '$.rig.text')")} THEN 'peer'
                    ELSE 'measured' END AS source,
               coalesce(TRY_CAST(json_extract({m}, '$.simulated') AS BOOLEAN), false) AS simulated,
               json_extract_string({m}, '$.status') AS status,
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
