"""Every figure of a report, in report order; a figure that cannot be drawn becomes a note, never a crash."""

from __future__ import annotations

import itertools
from collections.abc import Callable

import matplotlib

from suregrip.analysis.model import AnalysisResult
from suregrip.report.figure_style import RC, Figure
from suregrip.report.figures import fig_table_i, fig_table_ii, fig_table_iii, fig_table_iv
from suregrip.report.overlays import fig_detection, fig_map
from suregrip.report.traces import fig_force_cells, fig_force_traces, fig_grip_state, force_cells

PERCEPTION_PROCEDURES = ("detect", "slope", "evaluate")


def _safe(make: Callable[[], Figure], key: str, title: str) -> Figure:
    """A figure, or a note with the error if its data cannot be drawn: the report is still written."""
    try:
        with matplotlib.rc_context(RC):
            return make()
    except Exception as exc:  # noqa: BLE001 - a bad sample file must not cost the whole report
        return Figure(key, title, None, f"Figure could not be drawn: {type(exc).__name__}: {exc}")


def _safe_list(make: Callable[[], list[Figure]]) -> list[Figure]:
    """Figures that are files only (one per factor cell): none if they cannot be drawn (the page's figure of
    the same data says why)."""
    try:
        with matplotlib.rc_context(RC):
            return make()
    except Exception:  # noqa: BLE001 - a bad sample file must not cost the whole report
        return []


def _read_cells(result: AnalysisResult, key: str) -> tuple[dict, str] | Exception:
    """The force traces by factor cell, read once for the page's figure and the per-cell files; the error, if a
    sample file cannot be read, for the page's figure to name."""
    try:
        return force_cells(result, key)
    except Exception as exc:  # noqa: BLE001 - a bad sample file must not cost the whole report
        return exc


def _cells_or_raise(read: tuple[dict, str] | Exception) -> tuple[dict, str]:
    if isinstance(read, Exception):
        raise read
    return read


def make_figures(result: AnalysisResult, compare: AnalysisResult | None = None) -> list[Figure]:
    """Every figure the report can draw from this result; absent data gives a note instead."""
    traces = {key: _read_cells(result, key) for key in ("table_i", "table_ii")}
    figures = [
        _safe(lambda: fig_table_i(result, compare), "table_i", "Table I figure"),
        _safe(lambda: fig_force_traces("table_i", *_cells_or_raise(traces["table_i"])), "table_i",
              "Table I force traces"),
        _safe(lambda: fig_table_ii(result, compare), "table_ii", "Table II figure"),
        _safe(lambda: fig_force_traces("table_ii", *_cells_or_raise(traces["table_ii"])), "table_ii",
              "Table II force traces"),
        _safe(lambda: fig_table_iii(result, compare), "table_iii", "Table III figure"),
        _safe(lambda: fig_table_iv(result, compare), "table_iv", "Table IV figure"),
        _safe(lambda: fig_grip_state(result, compare), "grip_state", "Grip-state figure"),
    ]
    for key in ("table_i", "table_ii"):
        figures += _safe_list(lambda key=key: fig_force_cells(key, _cells_or_raise(traces[key])[0]))
    for f in figures:
        if f.key.startswith("force_"):
            f.name, f.key = f.name or f.key, f.key[len("force_"):]          # drawn in its table's section
    perception = [r for r in result.runs if r.procedure in PERCEPTION_PROCEDURES]
    for i, run in zip(itertools.count(1), perception, strict=False):
        figures.append(_safe(lambda run=run, i=i: fig_detection(run, i), "detection",
                             f"Detection overlay: {run.protocol}"))
    if not perception:
        figures.append(Figure("detection", "Detection overlay", None,
                              "No perception run (detect, slope or evaluate): overlay left out."))
    maps = [r for r in result.runs if r.procedure == "map"]
    for i, run in zip(itertools.count(1), maps, strict=False):
        figures.append(_safe(lambda run=run, i=i: fig_map(run, i), "map", f"Terrain map: {run.protocol}"))
    counts: dict[str, int] = {}
    for f in figures:
        base = f.name or f.key
        counts[base] = counts.get(base, 0) + 1
        f.ident = base if counts[base] == 1 else f"{base}-{counts[base]}"
    return figures
