"""Report figures drawn with matplotlib (no pyplot state) and returned as SVG text to inline in the HTML.

Each figure is built from the runs' tidy trials (docs/contracts.md §4.4) and raw samples, so it shows the
data behind a table rather than the table's formatted cells. A figure whose data is absent comes
back with `svg=None` and a note saying why, and a figure that fails to draw never stops the report.
"""

from __future__ import annotations

import io
import itertools
import json
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.figure import Figure as MplFigure
from matplotlib.patches import Patch

from suregrip.analysis.model import AnalysisResult, RunData, Threshold

PERCEPTION_PROCEDURES = ("detect", "slope", "evaluate")
MAX_OVERLAY_FRAMES = 3
MAX_TRACES_PER_CASE = 25

_RC = {
    "svg.fonttype": "none",       # text stays text: small files, selectable, rendered by the page's fonts
    "svg.hashsalt": "suregrip",   # deterministic ids, so the same data gives the same report
    "font.size": 9.0,
    "axes.titlesize": 10.0,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "legend.fontsize": 8.0,
    "legend.framealpha": 0.85,
}
_CASE_STYLE = {
    "grasp_success": ("#1b7f3b", "Case 1-1: successful grasp"),
    "grasp_fail": ("#c0392b", "Case 1-2: failed grasp"),
    "release_success": ("#1f5fa8", "Case 2-1: successful release"),
    "release_fail": ("#d68910", "Case 2-2: failed release"),
}


@dataclass
class Figure:
    """One report figure: its SVG, or why it is missing, and the table section it belongs to."""

    key: str                 # table key it illustrates (table_i ...), or "detection"
    title: str
    svg: str | None          # inline <svg>...</svg>, None when the data is absent
    note: str | None = None  # caption, or the reason the figure is left out
    ident: str = ""          # unique within the report (an HTML id)


# -- helpers -------------------------------------------------------------------------------------------------------

def _txt(value: object) -> str:
    """Data text for matplotlib with '$' escaped, so a sample name never switches on mathtext."""
    return str(value).replace("$", r"\$")


def _ok(df: pd.DataFrame) -> pd.DataFrame:
    """Trials that count: status ok (a table with no status column is taken as all ok)."""
    return df[df["status"].astype(str) == "ok"] if "status" in df.columns else df


def _has(df: pd.DataFrame, *cols: str) -> bool:
    return all(c in df.columns for c in cols)


def _threshold_value(result: AnalysisResult, name: str) -> float | None:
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


def _one_finger_set(run: RunData) -> bool:
    return "fingers" not in run.trials.columns or run.trials["fingers"].nunique(dropna=True) <= 1


def _trials(runs: Iterable[RunData], *cols: str) -> pd.DataFrame:
    """The ok trials of the runs that have all `cols`, concatenated, with rows missing a value dropped."""
    frames = [_ok(r.trials) for r in runs if _has(r.trials, *cols)]
    frames = [f for f in frames if len(f)]
    if not frames:
        return pd.DataFrame(columns=list(cols))
    df = pd.concat(frames, ignore_index=True)
    for c in cols:
        if c not in ("fingers", "case", "side", "sample", "gripper", "surface"):
            df[c] = pd.to_numeric(df[c], errors="coerce")
    return df.dropna(subset=list(cols))


_ID_RE = re.compile(r'\bid="([^"]+)"')


def _svg_text(fig: MplFigure, prefix: str) -> str:
    """The figure as an inline <svg>: no XML prolog, DOCTYPE, metadata or global style, ids made unique."""
    buf = io.StringIO()
    with matplotlib.rc_context(_RC):
        fig.savefig(buf, format="svg", metadata={"Date": None})
    s = buf.getvalue()
    s = s[s.index("<svg"):]
    s = re.sub(r"<metadata>.*?</metadata>\s*", "", s, flags=re.S)
    s = re.sub(r'<style type="text/css">.*?</style>\s*', "", s, flags=re.S)
    ids = set(_ID_RE.findall(s))
    if ids:
        # every id of this figure, and every reference to one, gets the figure's prefix: several figures share a page
        s = _ID_RE.sub(lambda m: f'id="{prefix}-{m.group(1)}"', s)
        s = re.sub(r'((?:xlink:)?href="#|url\(#)([^")]+)',
                   lambda m: m.group(1) + (f"{prefix}-{m.group(2)}" if m.group(2) in ids else m.group(2)), s)
    # drawn at its natural size, up to 1.2x wider on a wide screen, never wider than the page
    m = re.search(r'<svg[^>]*\bwidth="([\d.]+)pt"', s)
    max_px = float(m.group(1)) * 4 / 3 * 1.2 if m else 860.0
    s = s.replace("<svg ", f'<svg class="figure-svg" role="img" aria-label="{prefix}" '
                           f'style="max-width: {max_px:.0f}px" ', 1)
    return s


def _new_figure(width_in: float, height_in: float) -> MplFigure:
    """A matplotlib Figure outside pyplot (no global state, no GUI backend); drawn inside _safe's style context."""
    return MplFigure(figsize=(width_in, height_in), layout="constrained")


def _force_lines(ax, result: AnalysisResult) -> None:
    """F_p,min and the target force F* as horizontal lines, where derived."""
    f_min = _threshold_value(result, "F_p_min_N")
    target = _threshold_value(result, "target_force_N")
    if f_min is not None:
        ax.axhline(f_min, color="#c0392b", ls=":", lw=1.2, label=f"F_p,min = {f_min:.2f} N")
    if target is not None:
        ax.axhline(target, color="#7d3c98", ls="--", lw=1.2, label=f"F* = {target:.2f} N")


# -- table I: F_p against θ_s per pull angle -----------------------------------------------------------------------

def fig_table_i(result: AnalysisResult) -> Figure:
    """F_p against θ_s, one series per pull angle, mean ± SD, with F_p,min, F* and θ_s,min."""
    title = "Pull-off force F_p against surface inclination θ_s, per pull angle θ_p (cf. Table I)"
    runs = runs_for(result, "table_i", "pull", _one_finger_set)
    df = _trials(runs, "surface_incline_deg", "pull_angle_deg", "peak_force_N")
    if df.empty:
        return Figure("table_i", title, None, "No pull trials by inclination and pull angle: figure left out.")
    g = df.groupby(["pull_angle_deg", "surface_incline_deg"])["peak_force_N"].agg(["mean", "std", "count"])
    g = g.reset_index()
    angles = sorted(g["pull_angle_deg"].unique())
    inclines = sorted(g["surface_incline_deg"].unique())
    step = (np.diff(inclines).min() if len(inclines) > 1 else 10.0) * 0.02
    fig = _new_figure(7.4, 3.9)
    ax = fig.add_subplot()
    for i, angle in enumerate(angles):
        s = g[g["pull_angle_deg"] == angle]
        x = s["surface_incline_deg"].to_numpy(float) + (i - (len(angles) - 1) / 2) * step
        ax.errorbar(x, s["mean"], yerr=s["std"].fillna(0.0), marker="o", ms=4, capsize=3, lw=1.3,
                    label=f"θ_p = {angle:g}°")
    _force_lines(ax, result)
    th = _threshold_value(result, "theta_s_min_deg")
    if th is not None:
        ax.axvline(th, color="#555555", ls="-.", lw=1.0, label=f"θ_s,min = {th:g}°")
    ax.set_xticks(inclines)
    ax.set_xlabel("surface inclination θ_s [°]")
    ax.set_ylabel("pull-off force F_p [N]")
    ax.set_ylim(bottom=0)
    fig.legend(loc="outside right upper")
    n = int(g["count"].sum())
    return Figure("table_i", title, _svg_text(fig, "fig-table-i"),
                  f"Mean ± SD of {n} trials from {len(runs)} run(s); points of one inclination are spread apart "
                  "slightly so the error bars do not overlap.")


# -- table II: F_p per finger set coloured by f_u ------------------------------------------------------------------

def fig_table_ii(result: AnalysisResult) -> Figure:
    """F_p per finger set, bars coloured by the number of upper fingers f_u, with F* drawn."""
    title = "Pull-off force F_p per finger set, coloured by upper-finger count f_u (cf. Table II)"
    runs = runs_for(result, "table_ii", "pull", lambda r: not _one_finger_set(r))
    df = _trials(runs, "fingers", "peak_force_N")
    if df.empty:
        return Figure("table_ii", title, None, "No pull trials with several finger sets: figure left out.")
    for c in ("n_f", "n_u"):
        df[c] = pd.to_numeric(df[c], errors="coerce") if c in df.columns else np.nan
    g = df.groupby("fingers", sort=False).agg(mean=("peak_force_N", "mean"), sd=("peak_force_N", "std"),
                                               n=("peak_force_N", "count"), n_f=("n_f", "first"),
                                               n_u=("n_u", "first")).reset_index()
    g = g.sort_values(["n_f", "n_u"], kind="stable", na_position="last").reset_index(drop=True)
    fig = _new_figure(7.2, 4.0)
    ax = fig.add_subplot()
    f_u = g["n_u"].fillna(-1).astype(int)
    top = max(int(f_u.max()), 1)
    cmap = matplotlib.colormaps["viridis"]
    colours = [cmap(v / top) if v >= 0 else (0.6, 0.6, 0.6, 1.0) for v in f_u]
    x = np.arange(len(g))
    ax.bar(x, g["mean"], yerr=g["sd"].fillna(0.0), color=colours, capsize=3, edgecolor="#333333", lw=0.5)
    _force_lines(ax, result)
    handles = [Patch(color=cmap(v / top) if v >= 0 else (0.6, 0.6, 0.6, 1.0),
                     label=f"f_u = {v}" if v >= 0 else "f_u unknown") for v in sorted(set(f_u))]
    ax.set_xticks(x, [_txt(f) for f in g["fingers"]], rotation=35, ha="right", fontsize=7.5)
    ax.set_xlabel("fingers fitted")
    ax.set_ylabel("pull-off force F_p [N]")
    ax.set_ylim(bottom=0)
    ax.grid(axis="x", visible=False)
    fig.legend(handles=handles + ax.get_legend_handles_labels()[0], loc="outside right upper")
    return Figure("table_ii", title, _svg_text(fig, "fig-table-ii"),
                  f"Mean ± SD per finger set ({int(g['n'].sum())} trials), ordered by finger count n_f, then f_u.")


# -- table III: calculated against true positions ------------------------------------------------------------------

def fig_table_iii(result: AnalysisResult) -> Figure:
    """Calculated handhold positions against the measured ones, on the wall and as errors per hold."""
    title = "Calculated against true handhold positions (cf. Table III)"
    cols = ("handhold", "x_mm", "y_mm", "z_mm", "gt_x_mm", "gt_y_mm", "gt_z_mm")
    runs = runs_for(result, "table_iii", "detect")
    df = _trials(runs, *cols)
    if df.empty:
        return Figure("table_iii", title, None, "No localised handholds with ground truth: figure left out.")
    calc = df[["x_mm", "y_mm", "z_mm"]].to_numpy(float)
    true = df[["gt_x_mm", "gt_y_mm", "gt_z_mm"]].to_numpy(float)
    df["err3d_mm"] = np.linalg.norm(calc - true, axis=1)
    df["range_diff_mm"] = np.linalg.norm(calc, axis=1) - np.linalg.norm(true, axis=1)
    fig = _new_figure(7.4, 3.6)
    ax, bx = fig.subplots(1, 2, width_ratios=[1.25, 1])
    ax.scatter(df["gt_x_mm"], df["gt_y_mm"], s=140, facecolors="none", edgecolors="#333333", lw=1.2,
               label="true (measured)", zorder=3)
    ax.scatter(df["x_mm"], df["y_mm"], s=12, color="#d35400", label="calculated (each trial)", zorder=4)
    for hold, s in df.groupby("handhold"):
        gx, gy = s["gt_x_mm"].iloc[0], s["gt_y_mm"].iloc[0]
        ax.annotate(_txt(f"#{hold}"), (gx, gy), xytext=(9, 7), textcoords="offset points", fontsize=8)
    ax.set_xlabel("world x [mm] (along the wall)")
    ax.set_ylabel("world y [mm] (up the wall)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.15)
    ax.legend(loc="best")
    ax.set_title("(a) positions on the wall")
    g = df.groupby("handhold").agg(e=("err3d_mm", "mean"), es=("err3d_mm", "std"),
                                   r=("range_diff_mm", "mean"), rs=("range_diff_mm", "std")).reset_index()
    x = np.arange(len(g))
    bx.bar(x - 0.18, g["e"], 0.36, yerr=g["es"].fillna(0), capsize=2, color="#d35400", label="3-D error")
    bx.bar(x + 0.18, g["r"], 0.36, yerr=g["rs"].fillna(0), capsize=2, color="#5d6d7e",
           label="range difference |l_calc| − |l_true|")
    bx.axhline(0, color="black", lw=0.8)
    bx.set_xticks(x, [_txt(f"#{h}") for h in g["handhold"]])
    bx.set_xlabel("handhold")
    bx.set_ylabel("[mm]")
    bx.legend(loc="best", fontsize=7)
    bx.set_title("(b) errors per handhold")
    return Figure("table_iii", title, _svg_text(fig, "fig-table-iii"),
                  f"{len(df)} detections from {len(runs)} run(s). Both error measures are shown: the paper prints "
                  "a difference of ranges, the 3-D error is the distance between calculated and true position.")


# -- table IV: slopes per plane against the true slope -------------------------------------------------------------

def fig_table_iv(result: AnalysisResult) -> Figure:
    """Calculated contact slopes per section plane and side against the true slope, with θ_s,min."""
    title = "Contact slopes per section plane against the true slope (cf. Table IV)"
    runs = runs_for(result, "table_iv", "slope")
    df = _trials(runs, "plane", "side", "slope_deg")
    if df.empty:
        return Figure("table_iv", title, None, "No slope trials: figure left out.")
    fig = _new_figure(7.4, 3.7)
    ax = fig.add_subplot()
    planes = sorted(df["plane"].unique())
    pos = {p: i for i, p in enumerate(planes)}
    for side, dx, colour, label in (("L", -0.14, "#1f5fa8", "left finger"), ("R", 0.14, "#d35400", "right finger")):
        s = df[df["side"].astype(str).str.upper() == side]
        if s.empty:
            continue
        g = s.groupby("plane")["slope_deg"].agg(["mean", "std"]).reset_index()
        xs = np.array([pos[p] for p in g["plane"]], float) + dx
        ax.scatter(np.array([pos[p] for p in s["plane"]], float) + dx, s["slope_deg"], s=8, color=colour, alpha=0.35)
        ax.errorbar(xs, g["mean"], yerr=g["std"].fillna(0), fmt="o", ms=5, capsize=3, color=colour,
                    label=f"{label} (mean ± SD)")
    if "true_slope_deg" in df.columns:
        t = df.groupby("plane")["true_slope_deg"].mean()
        xs = np.array([pos[p] for p in t.index], float)
        ax.hlines(t.to_numpy(float), xs - 0.32, xs + 0.32, colors="black", lw=2, label="true slope", zorder=5)
    th = _threshold_value(result, "theta_s_min_deg")
    if th is not None:
        ax.axhline(th, color="#555555", ls="-.", lw=1.0, label=f"θ_s,min = {th:g}°")
    ax.set_xticks(range(len(planes)), [_txt(f"{p:g}") for p in planes])
    ax.set_xlabel("section plane")
    ax.set_ylabel("slope at contact θ_s [°]")
    fig.legend(loc="outside right upper")
    return Figure("table_iv", title, _svg_text(fig, "fig-table-iv"),
                  f"{len(df)} contacts from {len(runs)} run(s); small dots are single trials.")


# -- grip state: W_n time histories --------------------------------------------------------------------------------

def _gripstate_file(run: RunData, trial: int) -> Path | None:
    samples = run.samples_dir or (Path(run.path) / "samples")
    p = Path(samples) / f"trial{trial:04d}_gripstate.parquet"
    if p.is_file():
        return p
    hits = sorted(Path(samples).glob(f"trial{trial:04d}*gripstate.parquet")) if Path(samples).is_dir() else []
    return hits[0] if hits else None


def fig_grip_state(result: AnalysisResult) -> Figure:
    """W_n against time per case, closed and open gripper side by side, with W_th and its gap (cf. paper 001)."""
    title = "Evaluation function W_n over time per case, with the thresholds W_th (cf. paper 001, Figs. 7–8)"
    runs = runs_for(result, "grip_state", "grip_state")
    traces: dict[str, list[pd.DataFrame]] = {c: [] for c in _CASE_STYLE}
    for run in runs:
        if not _has(run.trials, "trial", "case"):
            continue
        for row in _ok(run.trials).itertuples(index=False):
            case = str(row.case)
            if case not in traces or len(traces[case]) >= MAX_TRACES_PER_CASE:
                continue
            try:
                p = _gripstate_file(run, int(row.trial))
            except (TypeError, ValueError):
                continue
            if p is None:
                continue
            s = pd.read_parquet(p, columns=None)
            if _has(s, "t_s", "W") and s["W"].notna().any():
                traces[case].append(s)
    if not any(traces.values()):
        return Figure("grip_state", title, None,
                      "No grip-state samples (samples/*_gripstate.parquet): figure left out.")
    fig = _new_figure(7.4, 4.0)
    axes = fig.subplots(1, 2, sharey=True)
    panels = ((axes[0], ("grasp_success", "grasp_fail"), "W_th_grasp", "gripper closed (grasp)"),
              (axes[1], ("release_success", "release_fail"), "W_th_release", "gripper open (release)"))
    for ax, cases, th_name, label in panels:
        for case in cases:
            colour, case_label = _CASE_STYLE[case]
            for i, s in enumerate(traces[case]):
                ax.plot(s["t_s"], s["W"], color=colour, lw=1.0, alpha=0.75, label=case_label if i == 0 else None)
        th = result.thresholds.get(th_name)
        value = _threshold_value(result, th_name)
        if th is not None and th.interval is not None and all(v is not None for v in th.interval):
            lo, hi = sorted(float(v) for v in th.interval)
            ax.axhspan(lo, hi, color="#999999", alpha=0.18, lw=0, label=f"gap [{lo:.2f}, {hi:.2f}]")
        if value is not None:
            ax.axhline(value, color="black", ls="--", lw=1.1, label=f"W_th = {value:.2f}")
        ax.set_title(label)
        ax.set_xlabel("time after the command t [s]")
        ax.set_ylim(-0.03, 1.05)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncols=2, fontsize=7, frameon=False)
    axes[0].set_ylabel("W_n")
    n = sum(len(v) for v in traces.values())
    return Figure("grip_state", title, _svg_text(fig, "fig-grip-state"),
                  f"{n} trials from {len(runs)} run(s); a hooked gripper stops the limb, so W_n stays near 1 "
                  f"(docs/contracts.md §5). At most {MAX_TRACES_PER_CASE} traces per case are drawn.")


# -- detection overlay ---------------------------------------------------------------------------------------------

def _intrinsics(run: RunData, frame: Path):
    """Intrinsics from a sidecar FRAME.json, else the manifest, else the typical D435i; and where they came from."""
    from suregrip.geometry import Intrinsics

    keys = ("width", "height", "fx", "fy", "ppx", "ppy")
    sidecar = frame.with_name(frame.name + ".json")
    candidates: list[tuple[str, object]] = []
    if sidecar.is_file():
        try:
            candidates.append(("sidecar", json.loads(sidecar.read_text())))
        except (OSError, json.JSONDecodeError):
            pass
    m = run.manifest or {}
    cam = m.get("camera") if isinstance(m.get("camera"), dict) else {}
    candidates += [("manifest", m.get("intrinsics")), ("manifest", cam.get("intrinsics")),
                   ("manifest", m.get("camera_intrinsics"))]
    for where, d in candidates:
        if isinstance(d, dict) and all(k in d for k in keys):
            try:
                return Intrinsics(**{k: d[k] for k in (*keys, "depth_units") if k in d}), where
            except Exception:  # noqa: BLE001 - bad recorded intrinsics: fall back to the typical camera
                continue
    return Intrinsics.d435i_640x480(), "typical D435i 640×480 (none recorded)"


def _gripper(run: RunData):
    from suregrip.gripper.model import GripperModel

    g = (run.manifest or {}).get("gripper")
    if isinstance(g, dict):
        try:
            return GripperModel(**g)
        except Exception:  # noqa: BLE001 - an unreadable gripper record: the default PSG-10
            pass
    return GripperModel()


def _overlay_frames(run: RunData) -> list[tuple[str, Path]]:
    """Up to MAX_OVERLAY_FRAMES first depth frames: one per sample for evaluate runs, else the first trial's."""
    samples = Path(run.samples_dir or Path(run.path) / "samples")
    if not samples.is_dir():
        return []
    df = _ok(run.trials)
    out: list[tuple[str, Path]] = []
    if run.procedure == "evaluate" and _has(df, "trial", "sample"):
        for sample, s in df.groupby("sample", sort=False):
            for trial in s["trial"]:
                p = samples / f"trial{int(trial):04d}_depth00.npy"
                if p.is_file():
                    out.append((str(sample), p))
                    break
            if len(out) >= MAX_OVERLAY_FRAMES:
                break
    if not out:
        trials = list(df["trial"]) if "trial" in df.columns else []
        for trial in trials:
            p = samples / f"trial{int(trial):04d}_depth00.npy"
            if p.is_file():
                out.append((f"trial {int(trial)}", p))
                break
    if not out:
        hits = sorted(samples.glob("*depth00.npy"))
        if hits:
            out.append((hits[0].stem, hits[0]))
    return out


def fig_detection(run: RunData, index: int) -> Figure:
    """Detected contours and centroids over one depth frame of a perception run (cf. paper 000, Figs. 7–8)."""
    from suregrip.gripper.evaluate import detect

    name = f"{run.protocol} ({Path(run.path).name})"
    title = f"Detection overlay: {name}"
    frames = _overlay_frames(run)
    if not frames:
        return Figure("detection", title, None, f"{name}: no depth frame samples/*depth00.npy: overlay left out.")
    gripper = _gripper(run)
    fig = _new_figure(3.5 * len(frames) + 0.6, 3.2)
    axes = np.atleast_1d(fig.subplots(1, len(frames)))
    sources = set()
    counts = []
    for ax, (label, path) in zip(axes, frames, strict=True):
        depth = np.load(path, allow_pickle=False)
        if depth.ndim != 2:
            raise ValueError(f"{path.name}: depth frame is not 2-D (shape {depth.shape})")
        intr, where = _intrinsics(run, path)
        sources.add(where)
        det = detect(depth, intr, gripper)
        mm = depth.astype(float) * intr.depth_scale_mm
        mm[depth == 0] = np.nan
        finite = mm[np.isfinite(mm)]
        vmin, vmax = (np.percentile(finite, [1, 99]) if finite.size else (0.0, 1.0))
        cmap = matplotlib.colormaps["cividis_r"].with_extremes(bad="#ffffff")
        im = ax.imshow(mm, cmap=cmap, vmin=vmin, vmax=vmax, interpolation="nearest")
        for h in det.handholds:
            c = np.asarray(h.contour_px).reshape(-1, 2)
            c = np.vstack([c, c[:1]])
            colour = "#00c853" if h.metrics.suitable else "#ff1744"
            ax.plot(c[:, 0], c[:, 1], color=colour, lw=1.4)
            u, v = float(h.centroid_px[0]), float(h.centroid_px[1])
            ax.plot([u], [v], "+", color=colour, ms=7, mew=1.5)
            ax.annotate(f"#{h.id} GR {h.metrics.GR:.1f}, f_u {h.metrics.f_u}", (u, v), xytext=(4, -6),
                        textcoords="offset points", fontsize=6.5, color="black",
                        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": colour, "alpha": 0.85, "lw": 0.6})
        counts.append(len(det.handholds))
        ax.set_title(_txt(label), fontsize=8.5)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.grid(False)
    fig.colorbar(im, ax=list(axes), shrink=0.8, label="depth [mm]")
    return Figure("detection", title, _svg_text(fig, f"fig-detect-{index}"),
                  f"{' + '.join(str(c) for c in counts)} handhold(s) detected in the first depth frame"
                  f"{'s' if len(counts) > 1 else ''}; green outline = suitable, red = unsuitable, white = no depth; "
                  f"intrinsics: {', '.join(sorted(sources))}.")


# -- all of them ---------------------------------------------------------------------------------------------------

def _safe(make: Callable[[], Figure], key: str, title: str) -> Figure:
    """A figure, or a note with the error if its data cannot be drawn: the report is still written."""
    try:
        with matplotlib.rc_context(_RC):
            return make()
    except Exception as exc:  # noqa: BLE001 - a bad sample file must not cost the whole report
        return Figure(key, title, None, f"Figure could not be drawn: {type(exc).__name__}: {exc}")


def make_figures(result: AnalysisResult) -> list[Figure]:
    """Every figure the report can draw from this result, in report order; absent data gives a note instead."""
    figures = [
        _safe(lambda: fig_table_i(result), "table_i", "Table I figure"),
        _safe(lambda: fig_table_ii(result), "table_ii", "Table II figure"),
        _safe(lambda: fig_table_iii(result), "table_iii", "Table III figure"),
        _safe(lambda: fig_table_iv(result), "table_iv", "Table IV figure"),
        _safe(lambda: fig_grip_state(result), "grip_state", "Grip-state figure"),
    ]
    perception = [r for r in result.runs if r.procedure in PERCEPTION_PROCEDURES]
    for i, run in zip(itertools.count(1), perception, strict=False):
        figures.append(_safe(lambda run=run, i=i: fig_detection(run, i), "detection",
                             f"Detection overlay: {run.protocol}"))
    if not perception:
        figures.append(Figure("detection", "Detection overlay", None,
                              "No perception run (detect, slope or evaluate): overlay left out."))
    counts: dict[str, int] = {}
    for f in figures:
        counts[f.key] = counts.get(f.key, 0) + 1
        f.ident = f.key if counts[f.key] == 1 else f"{f.key}-{counts[f.key]}"
    return figures
