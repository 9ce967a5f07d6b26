"""The HTML report: one self-contained page (inline CSS and SVG) rendered from an AnalysisResult with jinja2.

Autoescape is on for every template (operator names, notes and file names reach the page); the only
markup let through unescaped is the SVG that figures.py produced.
"""

from __future__ import annotations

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
from suregrip.report.cells import format_frame, format_value, is_missing, is_numeric_column, numeric
from suregrip.report.compare import compare_table, compare_thresholds, key_columns
from suregrip.report.compare import delta as delta_of
from suregrip.report.figure_set import make_figures
from suregrip.report.figure_style import Figure
from suregrip.report.printable import printable
from suregrip.report.shapes import parts as shape_parts

__all__ = ["compare_table", "key_columns", "numeric", "render_html"]

TEMPLATES = Path(__file__).resolve().parent / "templates"
TABLE_ORDER = ("table_i", "table_ii", "table_iii", "table_iv", "samples", "grip_state", "map")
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


# -- sections of the page ------------------------------------------------------------------------------------------

def ordered_keys(keys: set[str] | list[str], order: tuple[str, ...]) -> list[str]:
    keys = list(keys)
    return [k for k in order if k in keys] + sorted(k for k in keys if k not in order)


@dataclass
class PartView:
    """One printed table of a section (Table IV has three) as strings for the template."""

    caption: str
    columns: list[str]
    numeric: list[bool]
    rows: list[list[str]]
    n_rows: int


@dataclass
class TableView:
    key: str
    title: str
    parts: list[PartView]
    notes: list[str]
    runs: list[str]
    wide: bool
    figures: list[Figure] = field(default_factory=list)

    @property
    def rows(self) -> list[list[str]]:
        return [r for p in self.parts for r in p.rows]


def table_view(t: TableResult) -> TableView:
    """A table in the paper's shape, as strings for the template, cut at MAX_HTML_ROWS rows."""
    views = []
    for part in shape_parts(t):
        df = part.frame
        views.append(PartView(part.caption, [str(c) for c in df.columns],
                              [is_numeric_column(df[c]) for c in df.columns], format_frame(df, MAX_HTML_ROWS), len(df)))
    return TableView(t.key, t.title, views, list(t.notes), [str(p) for p in t.runs],
                     wide=max((len(v.columns) for v in views), default=0) > 9)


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
        "kind": run.kind,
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
        delta = delta_of(th.value, th.published)[0]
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
        "published_note": th.published_note, "undetermined": th.undetermined,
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
    if any(r.kind == "measured" for r in result.runs):
        kinds.append("measured runs")
    if result.peer:
        kinds.append("peer runs")
    if result.simulated:
        kinds.append("simulated runs")
    names = ", ".join(sorted({f"{Path(r.path).parent.name}/{Path(r.path).name}" for r in result.runs})[:6])
    return (" and ".join(kinds) or "an earlier result") + (f" ({names})" if names else "")


def _printable(value: object) -> object:
    """Every {{ value }} of the templates: plain text from the runs with its control characters as U+FFFD
    (markup made here, the figures and the CSS, is passed as it is)."""
    return printable(value) if isinstance(value, str) and not isinstance(value, Markup) else value


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATES)),
        autoescape=jinja2.select_autoescape(enabled_extensions=("html", "j2", "htm", "xml"), default=True),
        undefined=jinja2.StrictUndefined,
        finalize=_printable,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    return env


def render_html(result: AnalysisResult, compare: AnalysisResult | None = None,
                title: str = "SureGrip Lab report", figures: list[Figure] | None = None) -> str:
    """The report as one self-contained HTML page (inline CSS and SVG, no external resources)."""
    env = _environment()
    figures = make_figures(result, compare) if figures is None else figures
    cell_files = [f for f in figures if f.file_only]
    figures = [f for f in figures if not f.file_only]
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
            "peer": compare.peer,
            "published": compare.published,
            "tables": [compare_table(k, result.tables.get(k), compare.tables.get(k)) for k in keys],
            "thresholds": compare_thresholds(result, compare, THRESHOLD_LABELS, THRESHOLD_ORDER),
            "messages": list(compare.messages),
        }
    start, end = _dates(result.runs)
    css = (TEMPLATES / "report.css").read_text(encoding="utf-8")
    context = {
        "title": title,
        "css": Markup(css),
        "simulated": result.simulated,
        "published": result.published,
        "peer": result.peer,
        "simulated_runs": [run_view(r)["name"] for r in result.runs if r.simulated],
        "peer_runs": [run_view(r)["name"] for r in result.runs if r.kind == "peer"],
        "published_runs": [run_view(r)["name"] for r in result.runs if r.source == "published"],
        "runs": [run_view(r) for r in result.runs],
        "tables": tables,
        "orphan_figures": [f for f in orphan if f.svg],
        "absent_figures": [f for f in orphan if not f.svg],
        "detection_figures": detection,
        "thresholds": thresholds,
        "messages": list(result.messages),
        "pooling": list(result.pooling),
        "excluded": list(result.excluded),
        "incomplete": list(result.incomplete),
        "run_notes": [{"run": run_view(r)["name"], "trial": n.get("trial"), "text": n.get("text", "")}
                      for r in result.runs for n in r.notes],
        "failed_total": sum(r.n_failed for r in result.runs),
        "comparison": comparison,
        "version": __version__,
        "generated": time.strftime("%Y-%m-%d %H:%M:%S %z"),
        "date_start": start,
        "date_end": end,
        "dates": _span(start, end),
        "max_rows": MAX_HTML_ROWS,
        "svg": lambda f: Markup(f.svg) if f.svg else "",
        "cell_files": {k: [re.sub(r"[^A-Za-z0-9_-]+", "_", f.ident) for f in cell_files if f.key == k]
                       for k in {f.key for f in cell_files}},
    }
    return env.get_template("report.html.j2").render(**context)
