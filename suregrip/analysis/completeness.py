"""What each run was designed to do against what it did: incomplete runs and factor levels never run.

A threshold read off a table is only as good as the cells under it: θ_s,min picks the smallest inclination
that holds at every pull angle, so a cell that was designed but never run (a run killed at trial 20 of 48,
a level whose every trial failed) can change it. The design is read from the protocol text the manifest
keeps (factors × levels × repetitions, full factorial; docs/contracts.md §4.3), so nothing here needs the
protocol files. Pure: RunData and DataFrames in, sets and lines of text out.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import yaml

from suregrip.store.record import RunData

FINISHED = ("ok", "failed")


@dataclass(frozen=True)
class Design:
    """A run's design as its protocol text gives it: every factor's levels and the fixed values."""

    factors: dict[str, list]
    fixed: dict[str, object]
    repetitions: int

    def levels(self, name: str) -> list | None:
        if name in self.factors:
            return list(self.factors[name])
        if name in self.fixed:
            return [self.fixed[name]]
        return None


def level_key(value: object) -> object:
    """One spelling per level: 50, 50.0 and "50" are one level; a finger set is its text."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    if isinstance(value, bool):
        return str(value).lower()
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return str(value).strip()
    return round(x, 9) if math.isfinite(x) else str(value)


def show(value: object) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def run_design(run: RunData) -> Design | None:
    """The design of a run that executed a protocol; None for published, imported or unreadable ones."""
    m = run.manifest if isinstance(run.manifest, dict) else {}
    if run.source == "published" or m.get("imported_from") is not None:
        return None                      # the paper's rows or an import index decide what is there
    proto = m.get("protocol")
    text = proto.get("text") if isinstance(proto, dict) else None
    if not isinstance(text, str):
        return None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError:
        return None
    if not isinstance(doc, dict):
        return None
    factors = doc.get("factors") or {}
    fixed = doc.get("fixed") or {}
    reps = doc.get("repetitions", 1)
    if not isinstance(factors, dict) or not isinstance(fixed, dict) or not all(
            isinstance(v, list) and v for v in factors.values()):
        return None
    if isinstance(reps, bool) or not isinstance(reps, int) or reps < 1:
        reps = 1
    return Design({str(k): v for k, v in factors.items()}, {str(k): v for k, v in fixed.items()}, reps)


def designed_trials(run: RunData) -> int | None:
    """How many trials the run was to have: the manifest's n_trials, else the design's count."""
    n = run.manifest.get("n_trials") if isinstance(run.manifest, dict) else None
    if isinstance(n, int) and not isinstance(n, bool) and n >= 0:
        return n
    d = run_design(run)
    if d is None:
        return None
    return math.prod(len(v) for v in d.factors.values()) * d.repetitions


def _finished_trials(run: RunData) -> int:
    df = run.trials
    if not isinstance(df, pd.DataFrame) or df.empty or not {"trial", "status"} <= set(df.columns):
        return 0
    status = df["status"].astype(str).str.strip().str.lower()
    return int(pd.to_numeric(df.loc[status.isin(FINISHED), "trial"], errors="coerce").dropna().nunique())


def run_name(run: RunData) -> str:
    return f"{Path(run.path).parent.name}/{Path(run.path).name}"


def incomplete_runs(runs: list[RunData]) -> list[str]:
    """One line per run that did not finish its design: how far it got and how to go on."""
    lines = []
    for r in runs:
        if r.source == "published":
            continue
        status = r.manifest.get("status") if isinstance(r.manifest, dict) else None
        n_design = designed_trials(r)
        done = _finished_trials(r)
        short = n_design is not None and done < n_design
        if status == "complete" and not short:
            continue
        of = f"{done} of {n_design}" if n_design is not None else f"{done} of an unknown number of"
        if status == "running":
            why = "status running: killed or still going; labrun resume continues it"
        elif status == "aborted":
            why = "status aborted; labrun resume continues it"
        elif status == "complete":
            why = "status complete, yet trials are missing from trials.csv"
        else:
            why = f"status {status!r}" if status is not None else "the manifest gives no status"
        lines.append(f"INCOMPLETE RUN {run_name(r)}: {of} designed trials finished ({why})")
    return lines


def designed_cells(runs: list[RunData], names: list[str]) -> set[tuple] | None:
    """Every combination of `names` the runs' designs asked for; None when no run's design is known."""
    cells: set[tuple] = set()
    known = False
    for r in runs:
        d = run_design(r)
        if d is None:
            continue
        levels = [d.levels(n) for n in names]
        if any(lv is None for lv in levels):
            continue
        known = True
        cells |= {tuple(level_key(x) for x in combo) for combo in itertools.product(*levels)}  # type: ignore[misc]
    return cells if known else None


def present_cells(df: pd.DataFrame, names: list[str]) -> set[tuple]:
    if df is None or df.empty or not set(names) <= set(df.columns):
        return set()
    return {tuple(level_key(x) for x in row) for row in df[names].itertuples(index=False)}


def missing_cells(runs: list[RunData], df: pd.DataFrame, names: list[str]) -> list[tuple]:
    """Designed combinations of `names` without a single counted (ok, not excluded) row, sorted."""
    designed = designed_cells(runs, names)
    if not designed:
        return []
    gone = designed - present_cells(df, names)
    return sorted(gone, key=lambda c: tuple((0, x) if isinstance(x, float) else (1, str(x)) for x in c))


def describe_cells(cells: list[tuple], labels: list[str], limit: int = 8) -> str:
    """'θ_s = 70°, θ_p = 0°; θ_s = 70°, θ_p = 30°; … (12 cells)' for the reader."""
    def one(c: tuple) -> str:
        return ", ".join(f"{lab}{show(x)}" + ("°" if lab.startswith("θ") else "") for lab, x in zip(labels, c,
                                                                                                   strict=True))
    text = "; ".join(one(c) for c in cells[:limit])
    if len(cells) > limit:
        text += f"; … ({len(cells)} cells)"
    return text


def missing_levels(run: RunData, df: pd.DataFrame | None) -> list[str]:
    """Per factor of one run, the designed levels that have no counted row in its table."""
    d = run_design(run)
    if d is None:
        return []
    lines = []
    for name, levels in d.factors.items():
        if df is None or df.empty or name not in df.columns:
            seen: set = set()
        else:
            seen = {level_key(x) for x in df[name]}
        gone = [x for x in levels if level_key(x) not in seen]
        if gone:
            lines.append(f"{run_name(run)}: factor {name} level(s) {', '.join(show(x) for x in gone)} designed but "
                         f"without an ok trial (never run, failed or excluded)")
    return lines
