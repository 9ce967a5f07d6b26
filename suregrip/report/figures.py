"""The figures beside Tables I–IV, drawn from the runs' tidy trials, with the published values overlaid.

Each figure is built from the trials (docs/contracts.md §4.4), so it shows the data behind a table rather than the
table's formatted cells; where a published result is given (--compare results/paper) its values are drawn
as hollow black markers, joined on the same keys as the comparison. A figure whose data is absent comes
back with `svg=None` and a note saying why, and a figure that fails to draw never stops the report.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.patches import Patch

from suregrip.analysis.model import AnalysisResult, RunData, Threshold
from suregrip.report import figure_style as S
from suregrip.report.figure_style import Figure, drawn, new_figure, txt

PUBLISHED_STYLE = {"marker": "D", "mfc": "none", "mec": "black", "ms": 4.5, "ls": "none", "mew": 0.9}
TEXT_COLUMNS = ("fingers", "case", "side", "sample", "gripper", "surface")


# -- helpers -------------------------------------------------------------------------------------------------------

def ok_rows(df: pd.DataFrame) -> pd.DataFrame:
    """Trials that count: status ok (a table with no status column is taken as all ok)."""
    return df[df["status"].astype(str) == "ok"] if "status" in df.columns else df


def has(df: pd.DataFrame, *cols: str) -> bool:
    return all(c in df.columns for c in cols)


def threshold_value(result: AnalysisResult, name: str) -> float | None:
    th: Threshold | None = result.thresholds.get(name)
    if th is None or th.value is None:
        return None
    try:
        value = float(th.value)
    except (TypeError, ValueError):
        return None
    return value if np.isfinite(value) else None


def _same_path(a: Path, b: Path) -> bool:
    try:
        return Path(a).resolve() == Path(b).resolve()
    except OSError:
        return str(a) == str(b)


def runs_for(result: AnalysisResult, key: str, procedure: str,
             accept: Callable[[RunData], bool] | None = None) -> list[RunData]:
    """The runs behind a table: the ones it names, else every run of the procedure that `accept` takes."""
    table = result.tables.get(key)
    if table is not None and table.runs:
        named = [r for r in result.runs if any(_same_path(r.path, p) for p in table.runs)]
        if named:
            return named
    return [r for r in result.runs if r.procedure == procedure and (accept is None or accept(r))]


def one_finger_set(run: RunData) -> bool:
    return "fingers" not in run.trials.columns or run.trials["fingers"].nunique(dropna=True) <= 1


def trials_of(runs: Iterable[RunData], *cols: str) -> pd.DataFrame:
    """The ok, not excluded trials of the runs that have all `cols`, concatenated, rows missing a value dropped."""
    frames = []
    for r in runs:
        if not has(r.trials, *cols):
            continue
        f = ok_rows(r.trials)
        if r.excluded_trials and "trial" in f.columns:
            f = f[~pd.to_numeric(f["trial"], errors="coerce").isin(list(r.excluded_trials))]
        if len(f):
            frames.append(f.assign(_run=str(r.path)))
    if not frames:
        return pd.DataFrame(columns=list(cols))
    df = pd.concat(frames, ignore_index=True)
    for c in cols:
        if c not in TEXT_COLUMNS:
            df[c] = pd.to_numeric(df[c], errors="coerce")
    return df.dropna(subset=list(cols))


def published_frame(compare: AnalysisResult | None, key: str) -> pd.DataFrame | None:
    """The published table to overlay, when the comparison holds the papers' values."""
    if compare is None or not compare.published or key not in compare.tables:
        return None
    return compare.tables[key].frame


def force_lines(ax, result: AnalysisResult) -> None:
    """F_p,min and the target force F* as horizontal lines, where derived."""
    f_min = threshold_value(result, "F_p_min_N")
    target = threshold_value(result, "target_force_N")
    if f_min is not None:
        ax.axhline(f_min, color=S.OKABE_ITO[6], ls=":", lw=1.0, label=f"{S.F_P_MIN} = {f_min:.2f} N")
    if target is not None:
        ax.axhline(target, color=S.OKABE_ITO[7], ls="--", lw=1.0, label=f"{S.F_STAR} = {target:.2f} N")


def _published_label(compare: AnalysisResult | None) -> str:
    return "published (paper)" if compare is not None and compare.published else "compared"


# -- table I: F_p against θ_s per pull angle -----------------------------------------------------------------------

def fig_table_i(result: AnalysisResult, compare: AnalysisResult | None = None) -> Figure:
    """F_p against θ_s, one series per pull angle, mean ± SD, with F_p,min, F*, θ_s,min and the paper's means."""
    title = "Pull-off force F_p against surface inclination θ_s, per pull angle θ_p (cf. Table I)"
    runs = runs_for(result, "table_i", "pull", one_finger_set)
    df = trials_of(runs, "surface_incline_deg", "pull_angle_deg", "peak_force_N")
    if df.empty:
        return Figure("table_i", title, None, "No pull trials by inclination and pull angle: figure left out.")
    g = df.groupby(["pull_angle_deg", "surface_incline_deg"])["peak_force_N"].agg(["mean", "std", "count"])
    g = g.reset_index()
    angles = sorted(g["pull_angle_deg"].unique())
    inclines = sorted(g["surface_incline_deg"].unique())
    step = (np.diff(inclines).min() if len(inclines) > 1 else 10.0) * 0.03
    fig = new_figure(S.COLUMN_IN, 2.6)
    ax = fig.add_subplot()
    pub = published_frame(compare, "table_i")
    for i, angle in enumerate(angles):
        s = g[g["pull_angle_deg"] == angle]
        off = (i - (len(angles) - 1) / 2) * step
        x = s["surface_incline_deg"].to_numpy(float) + off
        line = ax.errorbar(x, s["mean"], yerr=s["std"].fillna(0.0), marker="o", ms=3, capsize=2, lw=1.0,
                           label=f"{S.THETA_P} = {angle:g}°")
        if pub is not None and {"θ_p [°]", "θ_s [°]", "F_p mean [N]"} <= set(pub.columns):
            p = pub[pd.to_numeric(pub["θ_p [°]"], errors="coerce") == angle]
            ax.plot(pd.to_numeric(p["θ_s [°]"], errors="coerce") + off, p["F_p mean [N]"], **{
                **PUBLISHED_STYLE, "mec": line[0].get_color()})
    if pub is not None:
        ax.plot([], [], **PUBLISHED_STYLE, label=_published_label(compare))
    force_lines(ax, result)
    th = threshold_value(result, "theta_s_min_deg")
    if th is not None:
        ax.axvline(th, color="#555555", ls="-.", lw=0.8, label=f"{S.THETA_S_MIN} = {th:g}°")
    ax.set_xticks(inclines)
    ax.set_xlabel(f"surface inclination {S.THETA_S} [°]")
    ax.set_ylabel(f"pull-off force {S.F_P} [N]")
    ax.set_ylim(bottom=0)
    ax.legend(loc="upper left", ncols=2)
    n = int(g["count"].sum())
    return drawn("table_i", title, fig, "fig-table-i",
                 f"Mean ± SD of {n} trials from {len(runs)} run(s)"
                 + ("; hollow diamonds: the paper's means" if pub is not None else "")
                 + "; points of one inclination are spread apart slightly so the error bars do not overlap.")


# -- table II: F_p per finger set coloured by f_u ------------------------------------------------------------------

def fig_table_ii(result: AnalysisResult, compare: AnalysisResult | None = None) -> Figure:
    """F_p per finger set, bars coloured by the number of upper fingers f_u, with F* and the paper's means."""
    title = "Pull-off force F_p per finger set, coloured by upper-finger count f_u (cf. Table II)"
    runs = runs_for(result, "table_ii", "pull", lambda r: not one_finger_set(r))
    df = trials_of(runs, "fingers", "peak_force_N")
    if df.empty:
        return Figure("table_ii", title, None, "No pull trials with several finger sets: figure left out.")
    for c in ("n_f", "n_u"):
        df[c] = pd.to_numeric(df[c], errors="coerce") if c in df.columns else np.nan
    g = df.groupby("fingers", sort=False).agg(mean=("peak_force_N", "mean"), sd=("peak_force_N", "std"),
                                               n=("peak_force_N", "count"), n_f=("n_f", "first"),
                                               n_u=("n_u", "first")).reset_index()
    g = g.sort_values(["n_f", "n_u"], kind="stable", na_position="last").reset_index(drop=True)
    fig = new_figure(S.PAGE_IN, 2.8)
    ax = fig.add_subplot()
    f_u = g["n_u"].fillna(-1).astype(int)
    top = max(int(f_u.max()), 1)
    cmap = matplotlib.colormaps[S.SEQUENTIAL]
    colours = [cmap(0.15 + 0.8 * v / top) if v >= 0 else (0.6, 0.6, 0.6, 1.0) for v in f_u]
    x = np.arange(len(g))
    ax.bar(x, g["mean"], yerr=g["sd"].fillna(0.0), color=colours, capsize=2, edgecolor="#333333", lw=0.4)
    pub = published_frame(compare, "table_ii")
    if pub is not None and {"Fingers", "F_p mean [N]"} <= set(pub.columns):
        by_set = dict(zip(pub["Fingers"].astype(str), pub["F_p mean [N]"], strict=True))
        ys = [by_set.get(str(f), np.nan) for f in g["fingers"]]      # joined on the finger set, never on position
        ax.plot(x, ys, **PUBLISHED_STYLE, label=_published_label(compare))
    force_lines(ax, result)
    handles = [Patch(color=cmap(0.15 + 0.8 * v / top) if v >= 0 else (0.6, 0.6, 0.6, 1.0),
                     label=f"{S.F_U} = {v}" if v >= 0 else f"{S.F_U} unknown") for v in sorted(set(f_u))]
    ax.set_xticks(x, [txt(f) for f in g["fingers"]], rotation=35, ha="right")
    ax.set_xlabel("fingers fitted")
    ax.set_ylabel(f"pull-off force {S.F_P} [N]")
    ax.set_ylim(bottom=0)
    ax.grid(axis="x", visible=False)
    fig.legend(handles=handles + ax.get_legend_handles_labels()[0], loc="outside right upper")
    return drawn("table_ii", title, fig, "fig-table-ii",
                 f"Mean ± SD per finger set ({int(g['n'].sum())} trials), ordered by finger count n_f, then f_u"
                 + ("; hollow diamonds: the paper's mean for the same finger set" if pub is not None else "") + ".")


# -- table III: calculated against true positions ------------------------------------------------------------------

def fig_table_iii(result: AnalysisResult, compare: AnalysisResult | None = None) -> Figure:
    """Calculated handhold positions against the measured ones, on the wall and as errors per hold."""
    title = "Calculated against true handhold positions (cf. Table III)"
    cols = ("handhold", "x_mm", "y_mm", "z_mm", "gt_x_mm", "gt_y_mm", "gt_z_mm")
    runs = runs_for(result, "table_iii", "detect")
    df = trials_of(runs, *cols)
    if df.empty:
        return Figure("table_iii", title, None, "No localised handholds with ground truth: figure left out.")
    calc = df[["x_mm", "y_mm", "z_mm"]].to_numpy(float)
    true = df[["gt_x_mm", "gt_y_mm", "gt_z_mm"]].to_numpy(float)
    df["err3d_mm"] = np.linalg.norm(calc - true, axis=1)
    df["range_diff_mm"] = np.linalg.norm(calc, axis=1) - np.linalg.norm(true, axis=1)
    fig = new_figure(S.PAGE_IN, 2.8)
    ax, bx = fig.subplots(1, 2, width_ratios=[1.25, 1])
    ax.scatter(df["gt_x_mm"], df["gt_y_mm"], s=90, facecolors="none", edgecolors="#333333", lw=0.9,
               label="true (measured)", zorder=3)
    ax.scatter(df["x_mm"], df["y_mm"], s=8, color=S.OKABE_ITO[6], label="calculated (each trial)", zorder=4)
    pub = published_frame(compare, "table_iii")
    if pub is not None and {"X [mm]", "Y [mm]"} <= set(pub.columns):
        p = pub[pd.to_numeric(pub["X [mm]"], errors="coerce").notna()]
        ax.plot(p["X [mm]"], p["Y [mm]"], **PUBLISHED_STYLE, label=_published_label(compare) + " calculated")
    for hold, s in df.groupby("handhold"):
        gx, gy = s["gt_x_mm"].iloc[0], s["gt_y_mm"].iloc[0]
        ax.annotate(txt(f"#{hold:g}"), (gx, gy), xytext=(7, 5), textcoords="offset points", fontsize=7)
    ax.set_xlabel("world $x$ [mm] (along the wall)")
    ax.set_ylabel("world $y$ [mm] (up the wall)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.15)
    ax.legend(loc="best")
    ax.set_title("(a) positions on the wall")
    g = df.groupby("handhold").agg(e=("err3d_mm", "mean"), es=("err3d_mm", "std"),
                                   r=("range_diff_mm", "mean"), rs=("range_diff_mm", "std")).reset_index()
    x = np.arange(len(g))
    bx.bar(x - 0.18, g["e"], 0.36, yerr=g["es"].fillna(0), capsize=2, color=S.OKABE_ITO[6], label="3-D error")
    bx.bar(x + 0.18, g["r"], 0.36, yerr=g["rs"].fillna(0), capsize=2, color=S.OKABE_ITO[5],
           label=r"range difference $|l_\mathrm{calc}| - |l_\mathrm{true}|$")
    bx.axhline(0, color="black", lw=0.6)
    bx.set_xticks(x, [txt(f"#{h:g}") for h in g["handhold"]])
    bx.set_xlabel("handhold (Table III id)")
    bx.set_ylabel("[mm]")
    bx.legend(loc="best")
    bx.set_title("(b) errors per handhold")
    return drawn("table_iii", title, fig, "fig-table-iii",
                 f"{len(df)} detections from {len(runs)} run(s). Both error measures are shown: the paper prints "
                 "a difference of ranges, the 3-D error is the distance between calculated and true position.")


# -- table IV: slopes per plane against the true slope -------------------------------------------------------------

def fig_table_iv(result: AnalysisResult, compare: AnalysisResult | None = None) -> Figure:
    """Calculated contact slopes per section plane and side against the true slope, with θ_s,min."""
    title = "Contact slopes per section plane against the true slope (cf. Table IV)"
    runs = runs_for(result, "table_iv", "slope")
    df = trials_of(runs, "plane", "side", "slope_deg")
    if df.empty:
        return Figure("table_iv", title, None, "No slope trials: figure left out.")
    fig = new_figure(S.COLUMN_IN, 2.6)
    ax = fig.add_subplot()
    planes = sorted(df["plane"].unique())
    pos = {p: i for i, p in enumerate(planes)}
    pub = published_frame(compare, "table_iv")
    for side, dx, colour, label in (("L", -0.14, S.OKABE_ITO[5], "left finger"),
                                    ("R", 0.14, S.OKABE_ITO[6], "right finger")):
        s = df[df["side"].astype(str).str.upper() == side]
        if s.empty:
            continue
        g = s.groupby("plane")["slope_deg"].agg(["mean", "std"]).reset_index()
        xs = np.array([pos[p] for p in g["plane"]], float) + dx
        ax.scatter(np.array([pos[p] for p in s["plane"]], float) + dx, s["slope_deg"], s=5, color=colour, alpha=0.35)
        ax.errorbar(xs, g["mean"], yerr=g["std"].fillna(0), fmt="o", ms=3.5, capsize=2, color=colour,
                    label=f"{label} (mean ± SD)")
        col = f"Slope {side} [°]"
        if pub is not None and {"Plane", col} <= set(pub.columns):
            p = pub[pd.to_numeric(pub["Plane"], errors="coerce").isin(planes)]
            px = np.array([pos[v] for v in pd.to_numeric(p["Plane"])], float) + dx
            ax.plot(px, p[col], **{**PUBLISHED_STYLE, "mec": colour})
    if pub is not None:
        ax.plot([], [], **PUBLISHED_STYLE, label=_published_label(compare))
    if "true_slope_deg" in df.columns:
        t = df.groupby("plane")["true_slope_deg"].mean()
        xs = np.array([pos[p] for p in t.index], float)
        ax.hlines(t.to_numpy(float), xs - 0.32, xs + 0.32, colors="black", lw=1.5, label="true slope", zorder=5)
    th = threshold_value(result, "theta_s_min_deg")
    if th is not None:
        ax.axhline(th, color="#555555", ls="-.", lw=0.8, label=f"{S.THETA_S_MIN} = {th:g}°")
    ax.set_xticks(range(len(planes)), [txt(f"{p:g}") for p in planes])
    ax.set_xlabel("section plane")
    ax.set_ylabel(f"slope at contact {S.THETA_S} [°]")
    ax.legend(loc="best")
    return drawn("table_iv", title, fig, "fig-table-iv",
                 f"{len(df)} contacts from {len(runs)} run(s); small dots are single trials"
                 + ("; hollow diamonds: the paper's slopes" if pub is not None else "") + ".")
