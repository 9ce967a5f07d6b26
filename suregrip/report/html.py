"""The HTML report: one self-contained page (inline CSS and SVG) rendered from an AnalysisResult with jinja2.

Autoescape is on for every template (operator names, notes and file names reach the page); the only
markup let through unescaped is the SVG that figures.py produced.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import jinja2
import numpy as np
import pandas as pd
from markupsafe import Markup

from suregrip import __version__
from suregrip.analysis.model import AnalysisResult, RunData, TableResult, Threshold
from suregrip.report.figures import Figure, make_figures

TEMPLATES = Path(__file__).resolve().parent / "templates"
TABLE_ORDER = ("table_i", "table_ii", "table_iii", "table_iv", "samples", "grip_state")
THRESHOLD_ORDER = ("F_p_min_N", "target_force_N", "theta_s_min_deg", "theta_s_min_theory_deg", "GR_min", "f_u_min",
                   "W_th_grasp", "W_th_release")
THRESHOLD_LABELS = {
    "F_p_min_N": ("F_p,min", "N", "minimum pull force per gripper"),
    "target_force_N": ("F*", "N", "target force (F_p,min × safety factor)"),
    "theta_s_min_deg": ("θ_s,min", "°", "minimum surface slope, from the pull tests"),
    "theta_s_min_theory_deg": ("θ_s,min (theory)", "°", "minimum surface slope from eq. (4): α + atan(1/μ_s)"),
    "GR_min": ("GR_min", "", "minimum grasp rating"),
    "f_u_min": ("f_u,min", "", "minimum number of qualifying upper fingers"),
    "W_th_grasp": ("W_th (grasp)", "", "grip-state threshold with the gripper closed"),
    "W_th_release": ("W_th (release)", "", "grip-state threshold with the gripper open"),
}
MAX_HTML_ROWS = 500          # a longer table is cut in the page (the .tex files keep every row)
MAX_COMPARE_COLUMNS = 7      # value columns per compared table; a wider one is split, keys repeated
RELATIVE_FLAG = 0.10         # a compared value that moved by more than this share is highlighted

_NUMBER_RE = re.compile(r"^\s*±?\s*([-+−]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)\s*(?:±.*|\(.*\)|%)?\s*$")


# -- cell formatting (shared with tex.py) --------------------------------------------------------------------------

def is_missing(value: object) -> bool:
    """True for None, NaN and pandas' NA, which all print as a dash."""
    if value is None or value is pd.NA or value is pd.NaT:
        return True
    try:
        return bool(isinstance(value, float | np.floating) and math.isnan(value))
    except TypeError:
        return False


def format_value(value: object, integral: bool = False) -> str:
    """A cell as people read it: floats to two decimals (whole if the column is), yes/no, – when missing."""
    if is_missing(value):
        return "–"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        v = float(value)
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        if integral and v.is_integer():
            return str(int(v))
        return f"{v:.2f}" if abs(v) < 1000 else f"{v:.1f}"
    if isinstance(value, tuple | list):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return str(value)


def integral_column(series: pd.Series) -> bool:
    """A float column whose values are all whole numbers (an inclination, a count) prints without decimals."""
    if not pd.api.types.is_float_dtype(series):
        return False
    vals = series.dropna().to_numpy(float)
    vals = vals[np.isfinite(vals)]
    return bool(len(vals)) and bool(np.all(vals == np.round(vals)))


def format_column(series: pd.Series) -> list[str]:
    """Every cell of a column, formatted alike."""
    integral = integral_column(series)
    return [format_value(v, integral) for v in series]


def format_frame(df: pd.DataFrame, max_rows: int | None = None) -> list[list[str]]:
    """A DataFrame as rows of strings, column by column so that a column's numbers share one format."""
    head = df if max_rows is None else df.head(max_rows)
    cols = [format_column(head.iloc[:, i]) for i in range(head.shape[1])]
    return [list(r) for r in zip(*cols, strict=True)] if cols else [[] for _ in range(len(head))]


def numeric(value: object) -> float | None:
    """The number a cell holds (also '11.75 ± 0.8 (4)' or '±1.87'), or None for text and missing values."""
    if is_missing(value) or isinstance(value, bool | np.bool_):
        return None
    if isinstance(value, int | float | np.integer | np.floating):
        v = float(value)
        return v if math.isfinite(v) else None
    m = _NUMBER_RE.match(str(value))
    return float(m.group(1).replace("−", "-")) if m else None


def is_numeric_column(series: pd.Series) -> bool:
    """A column to right-align: numbers, or text that reads as numbers everywhere it is given."""
    if pd.api.types.is_bool_dtype(series):
        return False
    if pd.api.types.is_numeric_dtype(series):
        return True
    vals = [v for v in series if not is_missing(v)]
    return bool(vals) and all(numeric(v) is not None for v in vals)


# -- comparison ----------------------------------------------------------------------------------------------------

def _key_like(series: pd.Series) -> bool:
    """A column that can identify rows: text, integers, booleans, or floats that are all whole numbers."""
    if pd.api.types.is_float_dtype(series):
        return not series.isna().any() and integral_column(series)
    if series.isna().any():
        return False
    # text that reads as a measured number ('11.75 ± 0.8 (4)', '±1.87') is a value, not a key
    return not any(numeric(v) is not None and re.search(r"[.±]", str(v)) for v in series)


def _key_text(value: object) -> str:
    v = numeric(value) if isinstance(value, int | float | np.integer | np.floating) else None
    if v is not None and float(v).is_integer():
        return str(int(v))
    return str(value).strip()


def key_columns(a: pd.DataFrame, b: pd.DataFrame) -> list[str] | None:
    """The shortest run of leading key-like columns, shared by both frames, that identifies each row in both."""
    prefix: list[str] = []
    for col in a.columns:
        if col not in b.columns or not _key_like(a[col]) or not _key_like(b[col]):
            break
        prefix.append(col)
        ka = a[prefix].map(_key_text) if len(a) else a[prefix]
        kb = b[prefix].map(_key_text) if len(b) else b[prefix]
        if not ka.duplicated().any() and not kb.duplicated().any():
            return prefix
    return None


@dataclass
class CompareCell:
    """One cell of a compared table: the new value, the earlier one and their difference."""

    new: str
    old: str | None = None
    delta: str | None = None
    flag: str = ""             # "", "changed", "big", "new", "gone"
    numeric: bool = False


@dataclass
class CompareTable:
    """A table beside its earlier version, aligned row by row on its key columns."""

    key: str
    title: str
    aligned: bool
    keys: list[str] = field(default_factory=list)
    columns: list[str] = field(default_factory=list)
    numeric: list[bool] = field(default_factory=list)       # per value column: right-aligned
    rows: list[list[CompareCell]] = field(default_factory=list)
    note: str | None = None
    n_changed: int = 0

    @property
    def chunks(self) -> list[list[int]]:
        """Value columns in groups of MAX_COMPARE_COLUMNS, so a wide comparison fits a page."""
        idx = list(range(len(self.columns)))
        return [idx[i:i + MAX_COMPARE_COLUMNS] for i in range(0, len(idx), MAX_COMPARE_COLUMNS)] or [[]]


def _delta(new: object, old: object) -> tuple[str | None, str]:
    """The difference new − old as text, and a flag: changed, big (more than RELATIVE_FLAG), new or gone."""
    if is_missing(old) and not is_missing(new):
        return None, "new"
    if is_missing(new) and not is_missing(old):
        return None, "gone"
    a, b = numeric(new), numeric(old)
    if a is None or b is None:
        same = format_value(new) == format_value(old)
        return (None if same else "changed"), ("" if same else "changed")
    d = a - b
    if abs(d) < 1e-9:
        return "=", ""
    rel = d / abs(b) if b != 0 else math.inf
    pct = rel * 100
    text = f"{d:+.2f}" + (f" ({pct:+.{1 if abs(pct) < 10 else 0}f} %)" if math.isfinite(rel) else "")
    return text.replace("-", "−"), ("big" if abs(rel) > RELATIVE_FLAG else "changed")


def compare_table(key: str, new: TableResult | None, old: TableResult | None) -> CompareTable:
    """The two versions of one table, aligned on their key columns where they share them."""
    title = (new or old).title if (new or old) else key
    if new is None or old is None:
        which = "this report" if old is None else "the comparison"
        return CompareTable(key, title, False, note=f"Only {'in ' + which}; nothing to compare.")
    a, b = new.frame, old.frame
    keys = key_columns(a, b)
    if not keys:
        return CompareTable(key, title, False,
                            note="The tables share no key columns that identify their rows; they are not compared "
                                 "cell by cell (see the comparison's own tables).")
    values = [c for c in a.columns if c not in keys and c in b.columns]
    values += [c for c in a.columns if c not in keys and c not in b.columns]
    out = CompareTable(key, title, True, keys=list(keys), columns=values,
                       numeric=[is_numeric_column(a[c]) for c in values])
    ia = {c: integral_column(a[c]) for c in a.columns}
    ib = {c: integral_column(b[c]) for c in b.columns}
    index_b = {tuple(_key_text(v) for v in row): i for i, row in enumerate(b[keys].itertuples(index=False))}
    seen: set[int] = set()
    for i, row in enumerate(a[keys].itertuples(index=False)):
        k = tuple(_key_text(v) for v in row)
        j = index_b.get(k)
        cells = [CompareCell(format_value(v, ia[c])) for c, v in zip(keys, row, strict=True)]
        for col in values:
            nv = a[col].iloc[i]
            cell = CompareCell(format_value(nv, ia[col]), numeric=numeric(nv) is not None)
            if j is None:
                cell.flag = "new"
            elif col not in b.columns:
                cell.flag = "new"
            else:
                ov = b[col].iloc[j]
                cell.old = format_value(ov, ib[col])
                cell.numeric = cell.numeric or numeric(ov) is not None
                cell.delta, cell.flag = _delta(nv, ov)
                out.n_changed += cell.flag in ("changed", "big")
            cells.append(cell)
        if j is not None:
            seen.add(j)
        out.rows.append(cells)
    for j in range(len(b)):
        if j in seen:
            continue
        cells = [CompareCell(format_value(b[c].iloc[j], ib[c]), flag="gone") for c in keys]
        for col in values:
            ov = b[col].iloc[j] if col in b.columns else None
            cells.append(CompareCell("–", old=format_value(ov, ib.get(col, False)), flag="gone"))
        out.rows.append(cells)
    return out


@dataclass
class CompareThreshold:
    name: str
    label: str
    new: str
    old: str
    delta: str | None
    flag: str


def compare_thresholds(new: AnalysisResult, old: AnalysisResult) -> list[CompareThreshold]:
    """Every threshold of either result beside the other's value, with the difference."""
    names = ordered_keys(set(new.thresholds) | set(old.thresholds), THRESHOLD_ORDER)
    out = []
    for name in names:
        a = new.thresholds.get(name)
        b = old.thresholds.get(name)
        av = a.value if a is not None else None
        bv = b.value if b is not None else None
        delta, flag = _delta(av, bv) if not (is_missing(av) and is_missing(bv)) else (None, "")
        delta = {"new": "only in this report", "gone": "only in the comparison"}.get(flag, delta)
        out.append(CompareThreshold(name, THRESHOLD_LABELS.get(name, (name, "", ""))[0], format_value(av, True),
                                    format_value(bv, True), delta, flag))
    return out


# -- sections of the page ------------------------------------------------------------------------------------------

def ordered_keys(keys: set[str] | list[str], order: tuple[str, ...]) -> list[str]:
    keys = list(keys)
    return [k for k in order if k in keys] + sorted(k for k in keys if k not in order)


@dataclass
class TableView:
    key: str
    title: str
    columns: list[str]
    numeric: list[bool]
    rows: list[list[str]]
    notes: list[str]
    runs: list[str]
    n_rows: int
    wide: bool
    figures: list[Figure] = field(default_factory=list)


def table_view(t: TableResult) -> TableView:
    """A table as strings for the template, cut at MAX_HTML_ROWS rows."""
    df = t.frame if isinstance(t.frame, pd.DataFrame) else pd.DataFrame()
    columns = [str(c) for c in df.columns]
    num = [is_numeric_column(df[c]) for c in df.columns]
    rows = format_frame(df, MAX_HTML_ROWS)
    return TableView(t.key, t.title, columns, num, rows, list(t.notes), [str(p) for p in t.runs], len(df),
                     wide=len(columns) > 9)


def _short(value: object, n: int) -> str:
    return "–" if is_missing(value) or value == "" else str(value)[:n]


def _when(stamp: object) -> str:
    """An ISO time stamp as 'YYYY-mm-dd HH:MM:SS' (the zone is in the full stamp's tooltip)."""
    if is_missing(stamp) or not str(stamp):
        return "–"
    m = re.match(r"(\d{4}-\d\d-\d\d)[T ](\d\d:\d\d(?::\d\d)?)", str(stamp))
    return f"{m.group(1)} {m.group(2)}" if m else str(stamp)[:40]


def _span(start: object, end: object) -> str:
    """Start and end of a run in few characters: the end's date is left out when it is the start's."""
    a, b = _when(start), _when(end)
    if b == "–" or b == a:
        return a
    if a[:10] == b[:10]:
        return f"{a} – {b[11:]}"
    return f"{a} – {b}"


def _n_trials(df: object) -> int:
    """Trials, not rows: detect and slope runs write one row per handhold or contact."""
    if not isinstance(df, pd.DataFrame):
        return 0
    return int(df["trial"].nunique()) if "trial" in df.columns else len(df)


def run_view(run: RunData) -> dict:
    """Provenance of one run as strings: protocol and its hash, rig, software and commit, operator, dates."""
    m = run.manifest or {}
    proto = m.get("protocol") if isinstance(m.get("protocol"), dict) else {}
    rig = m.get("rig") if isinstance(m.get("rig"), dict) else {"name": m.get("rig")}
    sw = m.get("software") if isinstance(m.get("software"), dict) else {}
    commit = sw.get("git_commit")
    dirty = sw.get("git_dirty")
    return {
        "name": f"{Path(run.path).parent.name}/{Path(run.path).name}",
        "path": str(run.path),
        "protocol": run.protocol or proto.get("name") or "–",
        "protocol_title": proto.get("title") or "",
        "sha256": proto.get("sha256") or "",
        "sha_short": _short(proto.get("sha256"), 12),
        "procedure": run.procedure,
        "rig": _short(rig.get("name"), 60),
        "simulated": run.simulated,
        "source": run.source,
        "version": _short(sw.get("version"), 20),
        "commit": _short(commit, 10),
        "commit_full": commit or "",
        "dirty": dirty,
        "operator": _short(m.get("operator"), 200),
        "host": _short(m.get("host"), 80),
        "seed": _short(m.get("seed"), 20),
        "start": _short(m.get("start"), 40),
        "end": _short(m.get("end"), 40),
        "when": _span(m.get("start"), m.get("end")),
        "status": _short(m.get("status"), 20),
        "n_trials": _n_trials(run.trials),
        "n_failed": run.n_failed,
        "simulation_note": m.get("simulation_note") or "",
        "devices": m.get("devices") if isinstance(m.get("devices"), dict) else {},
    }


MAX_INPUT_ROWS = 40


def _scalar_text(value: object) -> str:
    """A scalar input for people: numbers formatted, text as given (cut at 300 characters)."""
    if isinstance(value, dict):
        return "; ".join(f"{k} = {_scalar_text(v)}" for k, v in value.items())[:300]
    if isinstance(value, list | tuple):
        return ("[" + ", ".join(_scalar_text(v) for v in value) + "]")[:300]
    text = format_value(value, True) if isinstance(value, float | np.floating) else format_value(value)
    return text if len(text) <= 300 else text[:299] + "…"


def input_view(name: str, value: object) -> dict:
    """One threshold input: a line of text, or a small table for a list of records or a dict of records."""
    records: list[tuple[str | None, dict]] | None = None
    if isinstance(value, list | tuple) and value and all(isinstance(v, dict) for v in value):
        records = [(None, v) for v in value]
    elif isinstance(value, dict) and value and all(isinstance(v, dict) for v in value.values()):
        records = [(_scalar_text(k), v) for k, v in value.items()]
    if records is None:
        return {"name": name, "text": _scalar_text(value), "columns": None, "rows": None}
    columns: list[str] = []
    for _, rec in records:
        columns += [str(k) for k in rec if str(k) not in columns]
    keyed = any(k is not None for k, _ in records)
    shown = records[:MAX_INPUT_ROWS]
    as_text = [{str(k): v for k, v in rec.items()} for _, rec in shown]
    frame = pd.DataFrame([{c: rec.get(c) for c in columns} for rec in as_text], columns=columns)
    cells = format_frame(frame.map(lambda v: _scalar_text(v) if isinstance(v, dict | list | tuple) else v))
    rows = [([k] if keyed else []) + row for (k, _), row in zip(shown, cells, strict=True)]
    more = len(records) - MAX_INPUT_ROWS
    return {"name": name, "text": f"{len(records)} entries, first {MAX_INPUT_ROWS} shown" if more > 0 else None,
            "columns": ([""] if keyed else []) + columns, "rows": rows}


def threshold_view(name: str, th: Threshold) -> dict:
    """A threshold with everything that explains it, formatted for the template."""
    label, unit, words = THRESHOLD_LABELS.get(name, (name, "", ""))
    interval = None
    if th.interval is not None:
        interval = "[" + ", ".join(format_value(v) for v in th.interval) + "]"
    sf = None
    if th.sf_range is not None:
        sf = " – ".join(format_value(v, True) for v in th.sf_range)
    delta = None
    if th.published is not None and th.value is not None:
        delta = _delta(th.value, th.published)[0]
    def with_unit(text: str | None) -> str | None:
        return None if text is None else text + ("" if not unit or unit == "°" else " ") + unit

    return {
        "name": name, "label": label, "unit": unit, "words": words,
        "shown": with_unit(format_value(th.value, True)),
        "published_shown": None if th.published is None else with_unit(format_value(th.published, True)),
        "value": format_value(th.value, True), "absent": is_missing(th.value),
        "rule": th.rule or "", "inputs": [input_view(str(k), v) for k, v in (th.inputs or {}).items()],
        "interval": interval, "margin": None if th.margin is None else format_value(th.margin, True),
        "note": th.note, "overlap": th.overlap, "sf_range": sf,
        "published": None if th.published is None else format_value(th.published, True), "delta_published": delta,
    }


def _dates(runs: list[RunData]) -> tuple[str, str]:
    starts = sorted(str(r.manifest.get("start")) for r in runs if (r.manifest or {}).get("start"))
    ends = sorted(str(r.manifest.get("end")) for r in runs if (r.manifest or {}).get("end"))
    return (starts[0] if starts else "–"), (ends[-1] if ends else "–")


def _describe(result: AnalysisResult) -> str:
    """What a compared result is, in a few words, for the headings of the comparison."""
    kinds = []
    if result.published:
        kinds.append("published values (papers)")
    if any(r.source != "published" and not r.simulated for r in result.runs):
        kinds.append("measured runs")
    if result.simulated:
        kinds.append("simulated runs")
    names = ", ".join(sorted({f"{Path(r.path).parent.name}/{Path(r.path).name}" for r in result.runs})[:6])
    return (" and ".join(kinds) or "an earlier result") + (f" ({names})" if names else "")


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATES)),
        autoescape=jinja2.select_autoescape(enabled_extensions=("html", "j2", "htm", "xml"), default=True),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    return env


def render_html(result: AnalysisResult, compare: AnalysisResult | None = None,
                title: str = "SureGrip Lab report") -> str:
    """The report as one self-contained HTML page (inline CSS and SVG, no external resources)."""
    env = _environment()
    figures = make_figures(result)
    tables = [table_view(result.tables[k]) for k in ordered_keys(result.tables.keys(), TABLE_ORDER)]
    by_key = {t.key: t for t in tables}
    loose: list[Figure] = []
    for f in figures:
        if f.key in by_key:
            by_key[f.key].figures.append(f)
        else:
            loose.append(f)
    # a figure whose table is missing still belongs in the report (its data was there)
    detection = [f for f in loose if f.key == "detection"]
    orphan = [f for f in loose if f.key != "detection"]
    thresholds = [threshold_view(k, result.thresholds[k]) for k in ordered_keys(result.thresholds.keys(),
                                                                            THRESHOLD_ORDER)]
    comparison = None
    if compare is not None:
        keys = ordered_keys(set(result.tables) | set(compare.tables), TABLE_ORDER)
        comparison = {
            "label": _describe(compare),
            "simulated": compare.simulated,
            "published": compare.published,
            "tables": [compare_table(k, result.tables.get(k), compare.tables.get(k)) for k in keys],
            "thresholds": compare_thresholds(result, compare),
            "messages": list(compare.messages),
        }
    start, end = _dates(result.runs)
    css = (TEMPLATES / "report.css").read_text(encoding="utf-8")
    context = {
        "title": title,
        "css": Markup(css),
        "simulated": result.simulated,
        "published": result.published,
        "simulated_runs": [run_view(r)["name"] for r in result.runs if r.simulated],
        "published_runs": [run_view(r)["name"] for r in result.runs if r.source == "published"],
        "runs": [run_view(r) for r in result.runs],
        "tables": tables,
        "orphan_figures": [f for f in orphan if f.svg],
        "absent_figures": [f for f in orphan if not f.svg],
        "detection_figures": detection,
        "thresholds": thresholds,
        "messages": list(result.messages),
        "failed_total": sum(r.n_failed for r in result.runs),
        "comparison": comparison,
        "version": __version__,
        "generated": time.strftime("%Y-%m-%d %H:%M:%S %z"),
        "date_start": start,
        "date_end": end,
        "dates": _span(start, end),
        "max_rows": MAX_HTML_ROWS,
        "svg": lambda f: Markup(f.svg) if f.svg else "",
    }
    return env.get_template("report.html.j2").render(**context)
