"""What detection found, drawn over the frames it was found on, and the map_wall terrain maps.

The report reads run folders only: each detect, slope, evaluate and map trial stored its handholds beside
its frame (samples/trialNNNN_depthKK.handholds.json, samples/trialNNNN_map.handholds.json) with the frame's
sidecar (intrinsics, depth units, pose). Nothing is re-detected here, and the numbers drawn are the ids of
trials.csv (Table III's handhold ids where the procedure matched a hold to its ground truth).
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import numpy as np

from suregrip.report import figure_style as S
from suregrip.report.figure_style import Figure, drawn, new_figure, txt
from suregrip.report.figures import has, ok_rows
from suregrip.store.record import RunData

MAX_OVERLAY_FRAMES = 3
SEQUENTIAL_VIEWS = "viridis"
HANDHOLDS = ".handholds.json"
SUITABLE, UNSUITABLE = S.OKABE_ITO[3], S.OKABE_ITO[6]


def _read_json(path: Path) -> dict | None:
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return d if isinstance(d, dict) else None


def _samples(run: RunData) -> Path:
    return Path(run.samples_dir or Path(run.path) / "samples")


def overlay_frames(run: RunData) -> list[tuple[str, Path]]:
    """Up to MAX_OVERLAY_FRAMES first depth frames: one per sample for evaluate runs, else the first trial's."""
    samples = _samples(run)
    if not samples.is_dir():
        return []
    df = ok_rows(run.trials)
    out: list[tuple[str, Path]] = []
    if run.procedure == "evaluate" and has(df, "trial", "sample"):
        for sample, s in df.groupby("sample", sort=False):
            for trial in s["trial"]:
                p = samples / f"trial{int(trial):04d}_depth00.npy"
                if p.is_file():
                    out.append((str(sample), p))
                    break
            if len(out) >= MAX_OVERLAY_FRAMES:
                break
    if not out:
        for trial in (list(df["trial"].drop_duplicates()) if "trial" in df.columns else []):
            p = samples / f"trial{int(trial):04d}_depth00.npy"
            if p.is_file():
                out.append((f"trial {int(trial)}", p))
                break
    if not out:
        hits = sorted(samples.glob("*depth00.npy"))
        if hits:
            out.append((hits[0].stem, hits[0]))
    return out


def _depth_mm(path: Path) -> np.ndarray:
    depth = np.load(path, allow_pickle=False)
    if depth.ndim != 2:
        raise ValueError(f"{path.name}: depth frame is not 2-D (shape {depth.shape})")
    side = _read_json(path.with_name(path.name + ".json")) or {}
    units_m = float(side.get("depth_units", 0.001))
    mm = depth.astype(float) * units_m * 1000.0
    mm[depth == 0] = np.nan
    return mm


def _label(h: dict) -> str:
    ident = h.get("table_id") if h.get("table_id") is not None else h.get("id")
    return f"#{ident} GR {float(h.get('GR', float('nan'))):.1f}, $f_\\mathrm{{u}}$ {h.get('f_u', '–')}"


def _draw_holds(ax, holds: list[dict]) -> None:
    for h in holds:
        colour = SUITABLE if h.get("suitable") else UNSUITABLE
        c = np.asarray(h.get("contour_px") or [], float).reshape(-1, 2)
        if len(c):
            c = np.vstack([c, c[:1]])
            ax.plot(c[:, 0], c[:, 1], color=colour, lw=1.0)
        u, v = (float(x) for x in h.get("centroid_px", (np.nan, np.nan)))
        ax.plot([u], [v], "+", color=colour, ms=6, mew=1.2)
        ax.annotate(_label(h), (u, v), xytext=(4, -6), textcoords="offset points", fontsize=5.5, color="black",
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": colour, "alpha": 0.85, "lw": 0.5})


def fig_detection(run: RunData, index: int) -> Figure:
    """The stored detections over the first depth frames of a perception run (cf. paper 000, Figs. 7–8)."""
    name = f"{run.protocol} ({Path(run.path).name})"
    title = f"Detection overlay: {name}"
    frames = overlay_frames(run)
    if not frames:
        return Figure("detection", title, None, f"{name}: no depth frame samples/*depth00.npy: overlay left out.")
    fig = new_figure(min(S.PAGE_IN, 2.4 * len(frames) + 0.7), 2.3)
    axes = np.atleast_1d(fig.subplots(1, len(frames)))
    counts, missing = [], 0
    im = None
    for ax, (label, path) in zip(axes, frames, strict=True):
        mm = _depth_mm(path)
        finite = mm[np.isfinite(mm)]
        vmin, vmax = (np.percentile(finite, [1, 99]) if finite.size else (0.0, 1.0))
        cmap = matplotlib.colormaps[S.SEQUENTIAL + "_r"].with_extremes(bad="#ffffff")
        im = ax.imshow(mm, cmap=cmap, vmin=vmin, vmax=vmax, interpolation="nearest")
        stored = _read_json(path.with_name(path.stem + HANDHOLDS))
        if stored is None:
            missing += 1
            counts.append("?")
        else:
            holds = [h for h in stored.get("handholds", []) if isinstance(h, dict)]
            _draw_holds(ax, holds)
            counts.append(str(len(holds)))
        ax.set_title(txt(label), fontsize=7)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.grid(False)
    fig.colorbar(im, ax=list(axes), shrink=0.8, label="depth [mm]")
    note = (f"{' + '.join(counts)} handhold(s) stored with the first depth frame{'s' if len(counts) > 1 else ''}; "
            f"green outline = suitable, red = unsuitable, white = no depth; numbers are the ids of trials.csv.")
    if missing:
        note += (f" {missing} frame(s) have no stored handholds ({HANDHOLDS}: recorded before the runner kept "
                 f"them): the frame alone is drawn, nothing is re-detected.")
    return drawn("detection", title, fig, f"fig-detect-{index}", note)


# -- map_wall: the fused terrain map --------------------------------------------------------------------------------

def fig_map(run: RunData, index: int) -> Figure:
    """One map_wall trial's terrain map: relief, the views that saw each cell, and the handholds found on it."""
    name = f"{run.protocol} ({Path(run.path).name})"
    title = f"Terrain map: {name}"
    samples = _samples(run)
    df = ok_rows(run.trials)
    trials = list(df["trial"].drop_duplicates()) if "trial" in df.columns else []
    path = next((samples / f"trial{int(t):04d}_map.npy" for t in trials
                 if (samples / f"trial{int(t):04d}_map.npy").is_file()), None)
    if path is None:
        return Figure("map", title, None, f"{name}: no samples/trialNNNN_map.npy: map left out.")
    relief = np.load(path, allow_pickle=False).astype(float)
    side = _read_json(path.with_name(path.name + ".json")) or {}
    views_path = path.with_name(str(side.get("views") or path.stem + ".views.npy"))
    views = np.load(views_path, allow_pickle=False) if views_path.is_file() else None
    stored = _read_json(path.with_name(path.stem + HANDHOLDS)) or {}
    holds = [h for h in stored.get("handholds", []) if isinstance(h, dict)]
    fig = new_figure(S.PAGE_IN, 2.9)
    axes = fig.subplots(1, 2 if views is not None else 1, squeeze=False).ravel()
    cmap = matplotlib.colormaps[S.SEQUENTIAL].with_extremes(bad="#ffffff")
    im = axes[0].imshow(relief, cmap=cmap, interpolation="nearest")
    fig.colorbar(im, ax=axes[0], shrink=0.8, label="relief above the wall [mm]")
    _draw_holds(axes[0], holds)
    for h in holds:
        n_un = int(h.get("unobserved_fingers") or 0)
        if n_un:
            u, v = (float(x) for x in h.get("centroid_px", (np.nan, np.nan)))
            axes[0].annotate(f"{n_un} unobserved", (u, v), xytext=(4, 6), textcoords="offset points",
                             fontsize=5, color=UNSUITABLE)
    axes[0].set_title("(a) relief and handholds")
    if views is not None:
        vmax = max(int(views.max()), 1)
        vim = axes[1].imshow(views, cmap=matplotlib.colormaps[SEQUENTIAL_VIEWS].resampled(vmax + 1),
                             vmin=-0.5, vmax=vmax + 0.5, interpolation="nearest")
        fig.colorbar(vim, ax=axes[1], shrink=0.8, label="views that saw the cell", ticks=range(vmax + 1))
        axes[1].set_title("(b) views per cell")
    cell = float(side.get("cell_mm", 1.0))
    for ax in axes:
        ax.set_xlabel(f"cell ({cell:g} mm)")
        ax.grid(False)
    n_un = sum(int(h.get("unobserved_fingers") or 0) > 0 for h in holds)
    note = (f"{len(holds)} handhold(s) found on the map of trial {path.name[5:9].lstrip('0')}, {n_un} with a "
            f"finger contact no view measured; white = unseen cells. Numbers are the ids of trials.csv.")
    if not stored:
        note += " No stored handholds beside the map: only the map is drawn."
    return drawn("map", title, fig, f"fig-map-{index}", note)




