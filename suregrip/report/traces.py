"""Time histories from the runs' raw samples: pull force against time per factor cell, and W_n per grip case.

Read from samples/trialNNNN_force.parquet and samples/trialNNNN_gripstate.parquet (docs/contracts.md §4.3).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from suregrip.analysis.model import AnalysisResult, RunData
from suregrip.report import figure_style as S
from suregrip.report.figure_style import Figure, drawn, new_figure, txt
from suregrip.report.figures import has, ok_rows, one_finger_set, runs_for, threshold_value

MAX_TRACES_PER_CASE = 25
MAX_PANELS = 16
CASE_STYLE = {
    "grasp_success": (S.OKABE_ITO[3], "Case 1-1: successful grasp"),
    "grasp_fail": (S.OKABE_ITO[6], "Case 1-2: failed grasp"),
    "release_success": (S.OKABE_ITO[5], "Case 2-1: successful release"),
    "release_fail": (S.OKABE_ITO[1], "Case 2-2: failed release"),
}


def sample_files(run: RunData, name: str) -> dict[int, Path]:
    """Trial number -> its samples/trialNNNN_<name>.parquet (or, failing that, the first trialNNNN*<name>.parquet),
    from one listing of the folder: a 10,000-trial run is not globbed 10,000 times."""
    samples = Path(run.samples_dir or (Path(run.path) / "samples"))
    if not samples.is_dir():
        return {}
    pattern = re.compile(rf"trial(\d{{4,}}).*{re.escape(name)}\.parquet")
    found: dict[int, Path] = {}
    for p in sorted(samples.iterdir()):
        m = pattern.fullmatch(p.name)
        if m is None:
            continue
        trial = int(m.group(1))
        if trial not in found or p.name == f"trial{trial:04d}_{name}.parquet":
            found[trial] = p
    return found


def _counted(run: RunData) -> pd.DataFrame:
    df = ok_rows(run.trials)
    if run.excluded_trials and "trial" in df.columns:
        df = df[~pd.to_numeric(df["trial"], errors="coerce").isin(list(run.excluded_trials))]
    return df


# -- force against time --------------------------------------------------------------------------------------------

def _cells(runs: list[RunData], factors: list[str]) -> dict[tuple, list[pd.DataFrame]]:
    cells: dict[tuple, list[pd.DataFrame]] = {}
    for run in runs:
        df = _counted(run)
        if not has(df, "trial", *factors):
            continue
        files = sample_files(run, "force")
        for row in df.itertuples(index=False):
            p = files.get(int(row.trial))
            if p is None:
                continue
            s = pd.read_parquet(p)
            if has(s, "t_s", "force_N") and len(s):
                cells.setdefault(tuple(getattr(row, f) for f in factors), []).append(s)
    return cells


def force_cells(result: AnalysisResult, key: str) -> tuple[dict[tuple, list[pd.DataFrame]], str]:
    """The force traces of Table I (θ_s × θ_p) or Table II (finger set) trials by factor cell, and the cells' label."""
    if key == "table_i":
        factors, label = ["surface_incline_deg", "pull_angle_deg"], "θ_s × θ_p"
        runs = runs_for(result, "table_i", "pull", one_finger_set)
    else:
        factors, label = ["fingers"], "finger set"
        runs = runs_for(result, "table_ii", "pull", lambda r: not one_finger_set(r))
    return _cells(runs, factors), label


def _cell_title(key: str, name: tuple) -> str:
    if key == "table_i":
        return f"{S.THETA_S} = {float(name[0]):g}°, {S.THETA_P} = {float(name[1]):g}°"
    return txt(f"fingers {name[0]}")


def _draw_cell(ax, traces: list[pd.DataFrame]) -> None:
    for i, s in enumerate(traces):
        colour = S.OKABE_ITO[1 + i % 7]
        ax.plot(s["t_s"], s["force_N"], color=colour, lw=0.8)
        k = int(np.nanargmax(s["force_N"].to_numpy(float)))
        ax.plot([s["t_s"].iloc[k]], [s["force_N"].iloc[k]], "v", color=colour, ms=3.5)


def _sorted_cells(cells: dict) -> list[tuple]:
    return sorted(cells, key=lambda k: tuple(str(x).zfill(8) if isinstance(x, str) else x for x in k))


def fig_force_cells(key: str, cells: dict[tuple, list[pd.DataFrame]]) -> list[Figure]:
    """One column-wide figure per factor cell (every trial of it, each peak marked), as files for a paper: the
    page shows them together in fig_force_traces. Idents force_<table>-<levels>, e.g. force_table_i-60-30."""
    out = []
    for name in _sorted_cells(cells):
        fig = new_figure(S.COLUMN_IN, 2.2)
        ax = fig.subplots()
        _draw_cell(ax, cells[name])
        ax.set_title(_cell_title(key, name))
        ax.set_xlabel("time $t$ [s]")
        ax.set_ylabel(f"pull force {S.F_P} [N]")
        levels = "-".join(str(x if not isinstance(x, float) else f"{x:g}") for x in name)
        f = Figure(f"force_{key}", f"Pull force against time, {_cell_title(key, name)}", None,
                   f"{len(cells[name])} trials; a downward triangle marks each trial's peak.", mpl=fig, file_only=True)
        f.name = f"force_{key}-{levels}"
        out.append(f)
    return out


def fig_force_traces(key: str, cells: dict[tuple, list[pd.DataFrame]], label: str) -> Figure:
    """Force against time for every trial of each factor cell (one panel per cell), the peak of each marked."""
    title = f"Pull force against time per {label} cell ({'Table I' if key == 'table_i' else 'Table II'} trials)"
    if not cells:
        return Figure(f"force_{key}", title, None, "No force samples (samples/*_force.parquet): figure left out.")
    names = _sorted_cells(cells)
    shown = names[:MAX_PANELS]
    cols = 4 if len(shown) > 4 else len(shown)
    rows = math.ceil(len(shown) / cols)
    fig = new_figure(S.PAGE_IN, 1.35 * rows + 0.5)
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)).ravel()
    for ax, name in zip(axes, shown, strict=False):
        _draw_cell(ax, cells[name])
        ax.set_title(_cell_title(key, name), fontsize=7)
    for ax in axes[len(shown):]:
        ax.set_visible(False)
    fig.supxlabel("time $t$ [s]", fontsize=8)
    fig.supylabel(f"pull force {S.F_P} [N]", fontsize=8)
    n = sum(len(v) for v in cells.values())
    more = f" (first {MAX_PANELS} of {len(names)} cells)" if len(names) > MAX_PANELS else ""
    return drawn(f"force_{key}", title, fig, f"fig-force-{key.replace('_', '-')}",
                 f"{n} trials in {len(names)} cells{more}; a downward triangle marks each trial's peak, the value "
                 "in the table; each cell is also its own column-wide file, figures/force_"
                 f"{key}-<levels>.svg and .pdf.")


# -- grip state: W_n time histories --------------------------------------------------------------------------------

def fig_grip_state(result: AnalysisResult, compare: AnalysisResult | None = None) -> Figure:
    """W_n against time per case, closed and open gripper side by side, with W_th, its gap and the paper's."""
    title = "Evaluation function W_n over time per case, with the thresholds W_th (cf. paper 001, Figs. 7–8)"
    runs = runs_for(result, "grip_state", "grip_state")
    traces: dict[str, list[pd.DataFrame]] = {c: [] for c in CASE_STYLE}
    for run in runs:
        df = _counted(run)
        if not has(df, "trial", "case"):
            continue
        files = sample_files(run, "gripstate")
        for row in df.itertuples(index=False):
            case = str(row.case)
            if case not in traces or len(traces[case]) >= MAX_TRACES_PER_CASE:
                continue
            try:
                p = files.get(int(row.trial))
            except (TypeError, ValueError):
                continue
            if p is None:
                continue
            s = pd.read_parquet(p)
            if has(s, "t_s", "W") and s["W"].notna().any():
                traces[case].append(s)
    if not any(traces.values()):
        return Figure("grip_state", title, None,
                      "No grip-state samples (samples/*_gripstate.parquet): figure left out.")
    fig = new_figure(S.PAGE_IN, 2.8)
    axes = fig.subplots(1, 2, sharey=True)
    panels = ((axes[0], ("grasp_success", "grasp_fail"), "W_th_grasp", "gripper closed (grasp)"),
              (axes[1], ("release_success", "release_fail"), "W_th_release", "gripper open (release)"))
    for ax, cases, th_name, label in panels:
        for case in cases:
            colour, case_label = CASE_STYLE[case]
            for i, s in enumerate(traces[case]):
                ax.plot(s["t_s"], s["W"], color=colour, lw=0.8, alpha=0.75, label=case_label if i == 0 else None)
        th = result.thresholds.get(th_name)
        value = threshold_value(result, th_name)
        if th is not None and th.interval is not None and all(v is not None for v in th.interval):
            lo, hi = sorted(float(v) for v in th.interval)
            ax.axhspan(lo, hi, color="#999999", alpha=0.18, lw=0, label=f"gap [{lo:.2f}, {hi:.2f}]")
        if value is not None:
            ax.axhline(value, color="black", ls="--", lw=0.9, label=f"{S.W_TH} = {value:.2f}")
        if th is not None and th.published is not None:
            ax.axhline(th.published, color="black", ls=":", lw=0.9,
                       label=f"paper's gap midpoint {th.published:.3f}")
        ax.set_title(label)
        ax.set_xlabel("time after the command $t$ [s]")
        ax.set_ylim(-0.03, 1.05)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.25), ncols=2, frameon=False)
    axes[0].set_ylabel(S.W_N)
    n = sum(len(v) for v in traces.values())
    return drawn("grip_state", title, fig, "fig-grip-state",
                 f"{n} trials from {len(runs)} run(s); a hooked gripper stops the limb, so W_n stays near 1 "
                 f"(docs/contracts.md §5). At most {MAX_TRACES_PER_CASE} traces per case are drawn.")
