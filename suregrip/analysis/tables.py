"""Tables I–IV, the sample evaluation and the grip-state summary (pure: tidy DataFrames in, tables out).

Inputs are the ok rows of trials.csv (docs/contracts.md §4.4), concatenated over runs. Outputs have column names
for people, with units, in the papers' order; every derived column (distances, errors, GR) is computed
here from the recorded coordinates and counts, never taken from a printed table.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

#: relative to the printed digits: a computed value within this of the printed one agrees
PRINT_TOL = 0.015
#: errors at least this large are what paper 000's text calls the cases with missing depth (≈ ±20 mm, ±20°)
OUTLIER_ERROR = 10.0
#: column names for people of the factors a table may be split by
NAMES = {"surface": "Surface", "fingers": "Fingers", "surface_incline_deg": "θ_s [°]", "pull_angle_deg": "θ_p [°]"}
#: Table III's measured columns (the ground truth and its range are not measurements of this run)
TABLE_III_MEASURED = ["X [mm]", "Y [mm]", "Z [mm]", "Calc. dist. [mm]", "Range error [mm]", "3-D error [mm]"]


def whole(values) -> np.ndarray:
    """Whole numbers as ints for printing (1 not 1.0), anything else unchanged."""
    a = np.asarray(values)
    if a.dtype.kind == "f" and len(a) and np.isfinite(a).all() and (a == np.round(a)).all():
        return a.astype(int)
    if a.dtype.kind == "O":
        return np.array([int(x) if isinstance(x, float) and x.is_integer() else x for x in a], dtype=object)
    return a


# Table I ----------------------------------------------------------------------------------------

def table_i_cells(pull: pd.DataFrame, keys: list[str] | None = None) -> pd.DataFrame:
    """Mean, SD and n of the peak pull force per inclination × pull angle (plus any extra keys)."""
    keys = (keys or []) + ["surface_incline_deg", "pull_angle_deg"]
    g = pull.dropna(subset=["peak_force_N"]).groupby(keys, sort=True)["peak_force_N"]
    out = g.agg(mean_N="mean", sd_N="std", n="count").reset_index()
    out.loc[out["n"] < 2, "sd_N"] = np.nan
    return out


def table_i_frame(cells: pd.DataFrame, extra: list[str]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The long table (one row per cell) and the paper's layout (θ_s rows × θ_p columns, means in N)."""
    names = {"surface": "Surface", "fingers": "Fingers"}
    frame = cells.rename(columns={**names, "surface_incline_deg": "θ_s [°]", "pull_angle_deg": "θ_p [°]",
                                  "mean_N": "F_p mean [N]", "sd_N": "F_p SD [N]", "n": "n"})
    index = [names[k] for k in extra] + ["θ_s [°]"]
    wide = frame.pivot_table(index=index, columns="θ_p [°]", values="F_p mean [N]", aggfunc="first")
    wide.columns = [f"θ_p = {c:g}° [N]" for c in wide.columns]
    wide = wide.reset_index()
    for f in (frame, wide):
        for c in ("θ_s [°]", "θ_p [°]"):
            if c in f:
                f[c] = whole(f[c].to_numpy())
    return frame.reset_index(drop=True), wide


# Table II ---------------------------------------------------------------------------------------

def table_ii_sets(pull: pd.DataFrame, keys: list[str] | None = None) -> pd.DataFrame:
    """Per finger set: n_f, n_u, GR = n_f / n_t and the mean peak force, in the paper's order (n_f, n_u)."""
    keys = (keys or []) + ["fingers"]
    d = pull.dropna(subset=["peak_force_N"])
    g = d.groupby(keys, sort=False)
    out = g.agg(n_f=("n_f", "first"), n_u=("n_u", "first"), n_t=("n_t", "first"), mean_N=("peak_force_N", "mean"),
                sd_N=("peak_force_N", "std"), n=("peak_force_N", "count"),
                n_f_varies=("n_f", "nunique"), n_t_varies=("n_t", "nunique")).reset_index()
    out.loc[out["n"] < 2, "sd_N"] = np.nan
    out["GR"] = out["n_f"] / out["n_t"]
    out = out.sort_values(keys[:-1] + ["n_f", "n_u", "fingers"], kind="stable").reset_index(drop=True)
    return out


def table_ii_frame(sets: pd.DataFrame, extra: list[str], target_force_N: float | None) -> pd.DataFrame:
    names = {"surface": "Surface", "surface_incline_deg": "θ_s [°]", "pull_angle_deg": "θ_p [°]"}
    frame = pd.DataFrame({"No.": np.arange(1, len(sets) + 1)})
    for k in extra:
        frame[names.get(k, k)] = sets[k].to_numpy()
    frame["Fingers"] = sets["fingers"].to_numpy()
    frame["n_f"] = sets["n_f"].astype(int).to_numpy()
    frame["n_u"] = sets["n_u"].astype(int).to_numpy()
    frame["GR"] = sets["GR"].round(3).to_numpy()
    frame["F_p mean [N]"] = sets["mean_N"].to_numpy()
    frame["F_p SD [N]"] = sets["sd_N"].to_numpy()
    frame["n"] = sets["n"].astype(int).to_numpy()
    if target_force_N is not None:
        frame["F_p ≥ F*"] = (sets["mean_N"] >= target_force_N - 1e-9).to_numpy()
    return frame


# Table III --------------------------------------------------------------------------------------

def table_iii_positions(detect: pd.DataFrame) -> pd.DataFrame:
    """Per handhold: mean calculated world position over the trials that found it, and the ground truth."""
    d = detect.copy()
    d["found"] = d[["x_mm", "y_mm", "z_mm"]].notna().all(axis=1)
    g = d.groupby("handhold", sort=True)
    out = g.agg(x_mm=("x_mm", "mean"), y_mm=("y_mm", "mean"), z_mm=("z_mm", "mean"),
                gt_x_mm=("gt_x_mm", "mean"), gt_y_mm=("gt_y_mm", "mean"), gt_z_mm=("gt_z_mm", "mean"),
                n=("found", "sum"), n_trials=("found", "size"),
                gt_varies=("gt_x_mm", lambda s: s.max() - s.min() > 1e-9)).reset_index()
    calc = out[["x_mm", "y_mm", "z_mm"]].to_numpy(float)
    gt = out[["gt_x_mm", "gt_y_mm", "gt_z_mm"]].to_numpy(float)
    out["calc_dist_mm"] = np.linalg.norm(calc, axis=1)
    out["true_dist_mm"] = np.linalg.norm(gt, axis=1)
    out["range_error_mm"] = (out["calc_dist_mm"] - out["true_dist_mm"]).abs()
    out["error_3d_mm"] = np.linalg.norm(calc - gt, axis=1)
    return out


def table_iii_frame(pos: pd.DataFrame) -> tuple[pd.DataFrame, dict[str, float]]:
    frame = pd.DataFrame({
        "Handhold": whole(pos["handhold"].to_numpy()).astype(object),
        "X [mm]": pos["x_mm"].to_numpy(), "Y [mm]": pos["y_mm"].to_numpy(), "Z [mm]": pos["z_mm"].to_numpy(),
        "X_W [mm]": pos["gt_x_mm"].to_numpy(), "Y_W [mm]": pos["gt_y_mm"].to_numpy(),
        "Z_W [mm]": pos["gt_z_mm"].to_numpy(),
        "Calc. dist. [mm]": pos["calc_dist_mm"].to_numpy(), "True dist. [mm]": pos["true_dist_mm"].to_numpy(),
        "Range error [mm]": pos["range_error_mm"].to_numpy(), "3-D error [mm]": pos["error_3d_mm"].to_numpy(),
        "n": pos["n"].astype(int).to_numpy(),
    })
    summary = {
        "range_error_mean_mm": float(pos["range_error_mm"].mean()),
        "range_error_max_mm": float(pos["range_error_mm"].max()),
        "error_3d_mean_mm": float(pos["error_3d_mm"].mean()),
        "error_3d_max_mm": float(pos["error_3d_mm"].max()),
    }
    errs = ["Range error [mm]", "3-D error [mm]"]
    rows = pd.DataFrame([{"Handhold": "mean", **{c: frame[c].mean() for c in errs}},
                         {"Handhold": "max", **{c: frame[c].max() for c in errs}}])
    out = pd.concat([frame, rows], ignore_index=True)
    out["n"] = out["n"].astype("Int64")
    return out, summary


def table_iii_printed_notes(pos: pd.DataFrame, printed: list[dict], who: str) -> list[str]:
    """Where a printed Table III (distances and error per row) disagrees with its own coordinates."""
    notes: list[str] = []
    by_id = pos.set_index("handhold")
    true = {h: float(r["true_dist_mm"]) for h, r in by_id.iterrows()}
    calc = {h: float(r["calc_dist_mm"]) for h, r in by_id.iterrows()}
    rows = {int(p["handhold"]): p for p in printed}
    claimed: dict[int, int] = {}
    for h, p in sorted(rows.items()):
        if h not in by_id.index:
            notes.append(f"{who}: printed row for handhold {h} has no coordinates in the data")
            continue
        pt = float(p["true_dist_mm"])
        match = min(true, key=lambda k: abs(true[k] - pt))
        if abs(true[h] - pt) > PRINT_TOL and abs(true[match] - pt) <= PRINT_TOL:
            claimed[h] = match
    for h, other in sorted(claimed.items()):
        if claimed.get(other) == h and h < other:
            ph, po = rows[h], rows[other]
            notes.append(
                f"{who}: the distance columns of handholds {h} and {other} are swapped: row {h} prints "
                f"{ph['calc_dist_mm']:.2f} / {ph['true_dist_mm']:.2f} / ±{ph['error_mm']:.2f} mm, which belong to "
                f"handhold {other} (its ground truth is {true[other]:.2f} mm from the origin), and row {other} prints "
                f"{po['calc_dist_mm']:.2f} / {po['true_dist_mm']:.2f} / ±{po['error_mm']:.2f} mm, handhold {h}'s "
                f"({true[h]:.2f} mm)")
        elif claimed.get(other) != h:
            notes.append(f"{who}: row {h} prints true distance {rows[h]['true_dist_mm']:.2f} mm, the range of "
                         f"handhold {other}'s ground truth, not its own ({true[h]:.2f} mm)")
    for h, p in sorted(rows.items()):
        if h not in by_id.index:
            continue
        own = claimed.get(h, h)
        c = calc[own]
        pc = float(p["calc_dist_mm"])
        if abs(c - pc) > PRINT_TOL:
            r = by_id.loc[own]
            notes.append(f"{who}: row {h} prints calculated distance {pc:.2f} mm, but the norm of handhold {own}'s "
                         f"printed coordinates ({r['x_mm']:g}, {r['y_mm']:g}, {r['z_mm']:g}) is {c:.2f} mm")
    lines = []
    for h, p in sorted(rows.items()):
        if h not in by_id.index:
            continue
        r = by_id.loc[h]
        lines.append(f"{h}: printed ±{float(p['error_mm']):.2f}, range error {r['range_error_mm']:.2f}, "
                     f"3-D error {r['error_3d_mm']:.2f}")
    if lines:
        diff = all(abs(abs(float(p["calc_dist_mm"]) - float(p["true_dist_mm"])) - float(p["error_mm"])) <= PRINT_TOL
                   for p in rows.values())
        what = ("the printed error is a difference of the printed ranges (|calc. dist. − true dist.|)" if diff else
                "the printed error is not always the difference of the printed ranges")
        notes.append(f"{who}: {what}; computed from the printed coordinates (mm): " + "; ".join(lines))
        worst = max(rows.values(), key=lambda p: float(p["error_mm"]))
        found = [h for h in rows if h in by_id.index]
        e3 = by_id.loc[found, "error_3d_mm"]
        notes.append(f"{who}: the largest printed error is ±{float(worst['error_mm']):.2f} mm (row "
                     f"{int(worst['handhold'])}); the largest 3-D error of the printed coordinates is "
                     f"{float(e3.max()):.2f} mm (handhold {e3.idxmax():g})")
    return notes


# Table IV ---------------------------------------------------------------------------------------

def table_iv_contacts(slope: pd.DataFrame) -> pd.DataFrame:
    """Per plane and side: mean contact (u, v) and slope, CAD values, and the errors both ways."""
    g = slope.groupby(["plane", "side"], sort=True)
    out = g.agg(u_mm=("u_mm", "mean"), v_mm=("v_mm", "mean"), slope_deg=("slope_deg", "mean"),
                cad_u_mm=("cad_u_mm", "mean"), cad_v_mm=("cad_v_mm", "mean"),
                true_slope_deg=("true_slope_deg", "mean"), n=("u_mm", "count")).reset_index()
    out["dist_mm"] = np.hypot(out["u_mm"], out["v_mm"])
    out["cad_dist_mm"] = np.hypot(out["cad_u_mm"], out["cad_v_mm"])
    out["pos_error_mm"] = (out["dist_mm"] - out["cad_dist_mm"]).abs()
    out["error_2d_mm"] = np.hypot(out["u_mm"] - out["cad_u_mm"], out["v_mm"] - out["cad_v_mm"])
    out["slope_error_deg"] = (out["slope_deg"] - out["true_slope_deg"]).abs()
    return out


def table_iv_frame(c: pd.DataFrame) -> tuple[pd.DataFrame, dict[str, float]]:
    """Table IV's layout: one row per plane, left (L) and right (R) side by side, errors computed."""
    wide = c.pivot(index="plane", columns="side")
    planes = wide.index.to_numpy()

    def col(name: str, side: str) -> np.ndarray:
        return wide[(name, side)].to_numpy(float) if (name, side) in wide.columns else np.full(len(planes), np.nan)

    true_slope = np.nanmean(np.vstack([col("true_slope_deg", "L"), col("true_slope_deg", "R")]), axis=0) \
        if len(planes) else np.array([])
    frame = pd.DataFrame({
        "Plane": whole(planes).astype(object),
        "u_l [mm]": col("u_mm", "L"), "v_l [mm]": col("v_mm", "L"),
        "u_r [mm]": col("u_mm", "R"), "v_r [mm]": col("v_mm", "R"),
        "CAD u_l [mm]": col("cad_u_mm", "L"), "CAD u_r [mm]": col("cad_u_mm", "R"),
        "CAD v_l [mm]": col("cad_v_mm", "L"), "CAD v_r [mm]": col("cad_v_mm", "R"),
        "Dist. L [mm]": col("dist_mm", "L"), "Dist. R [mm]": col("dist_mm", "R"),
        "CAD dist. L [mm]": col("cad_dist_mm", "L"), "CAD dist. R [mm]": col("cad_dist_mm", "R"),
        "Slope L [°]": col("slope_deg", "L"), "Slope R [°]": col("slope_deg", "R"),
        "True slope [°]": true_slope,
        "Pos. error L [mm]": col("pos_error_mm", "L"), "Pos. error R [mm]": col("pos_error_mm", "R"),
        "2-D error L [mm]": col("error_2d_mm", "L"), "2-D error R [mm]": col("error_2d_mm", "R"),
        "Slope error L [°]": col("slope_error_deg", "L"), "Slope error R [°]": col("slope_error_deg", "R"),
        "n": whole(np.nanmin(np.vstack([col("n", "L"), col("n", "R")]), axis=0)) if len(planes) else [],
    })
    pos = c["pos_error_mm"].dropna()
    e2d = c["error_2d_mm"].dropna()
    se = c["slope_error_deg"].dropna()
    summary = {
        "pos_error_mean_mm": float(pos.mean()), "pos_error_max_mm": float(pos.max()),
        "error_2d_mean_mm": float(e2d.mean()), "error_2d_max_mm": float(e2d.max()),
        "slope_error_mean_deg": float(se.mean()), "slope_error_max_deg": float(se.max()),
        "pos_error_mean_without_outliers_mm": float(pos[pos < OUTLIER_ERROR].mean()),
        "slope_error_mean_without_outliers_deg": float(se[se < OUTLIER_ERROR].mean()),
    }
    errs = [k for k in frame.columns if "error" in k]
    mean_row = {"Plane": "mean", **{k: frame[k].mean() for k in errs}}
    out = pd.concat([frame, pd.DataFrame([mean_row])], ignore_index=True)
    out["n"] = out["n"].astype("Int64")
    return out, summary


def table_iv_measured(frame: pd.DataFrame) -> list[str]:
    """Table IV's measured columns: contacts, their distances, slopes and errors (not CAD, not the true slope)."""
    return [c for c in frame.columns if c not in ("Plane", "n") and not c.startswith(("CAD", "True"))]


def table_iv_printed_notes(c: pd.DataFrame, summary: dict[str, float], printed: dict, who: str) -> list[str]:
    """Where a printed Table IV (distances, errors, the text's averages) disagrees with its coordinates."""
    notes: list[str] = []
    rows = printed.get("rows", [])
    by = c.set_index(["plane", "side"])
    checks = [("dist_mm", "calc. distance", "mm"), ("cad_dist_mm", "true distance", "mm"),
              ("pos_error_mm", "position error", "mm"), ("slope_error_deg", "slope error", "°")]
    mismatched: set[str] = set()
    for p in rows:
        key = (int(p["plane"]), str(p["side"]))
        if key not in by.index:
            notes.append(f"{who}: printed row plane {key[0]} {key[1]} has no contact in the data")
            continue
        r = by.loc[key]
        for col, what, unit in checks:
            if col in p and p[col] is not None and abs(float(r[col]) - float(p[col])) > PRINT_TOL + 0.005:
                mismatched.add(col)
                notes.append(f"{who}: plane {key[0]} {key[1]}: printed {what} {p[col]:g} {unit}, computed from the "
                             f"printed contact {float(r[col]):.2f} {unit}")
    e = c.dropna(subset=["error_2d_mm"])
    if len(e) and rows and "pos_error_mm" not in mismatched:
        worst = e.loc[(e["error_2d_mm"] - e["pos_error_mm"]).idxmax()]
        notes.append(
            f"{who}: the printed position error is a difference of ranges (|‖(u, v)‖ − ‖CAD‖|), not the distance "
            f"between contact and CAD point; the 2-D error is {summary['error_2d_mean_mm']:.2f} mm on average "
            f"(max {summary['error_2d_max_mm']:.2f} mm) against {summary['pos_error_mean_mm']:.2f} mm, e.g. plane "
            f"{int(worst['plane'])} {worst['side']}: {worst['pos_error_mm']:.2f} mm as printed, "
            f"{worst['error_2d_mm']:.2f} mm between the points")
    text = printed.get("text", {})
    for key, what, unit, mean_all, mean_wo in (
            ("mean_pos_error_mm", "average position error", "mm", "pos_error_mean_mm",
             "pos_error_mean_without_outliers_mm"),
            ("mean_slope_error_deg", "average slope error", "°", "slope_error_mean_deg",
             "slope_error_mean_without_outliers_deg")):
        if key not in text:
            continue
        t = float(text[key])
        if abs(summary[mean_all] - t) > 0.05 * max(t, 1.0):
            u = unit if unit == "°" else " " + unit
            notes.append(f"{who}: the text's {what} ±{t:g}{u} is not the mean of the table "
                         f"({summary[mean_all]:.2f}{u}); without the errors ≥ {OUTLIER_ERROR:g}{u} that "
                         f"the text puts down to missing depth it is {summary[mean_wo]:.2f}{u}")
    return notes


# sample evaluation ------------------------------------------------------------------------------

def samples_frame(ev: pd.DataFrame, target_force_N: float | None, gr_min: float | None,
                  f_u_min: float | None) -> pd.DataFrame:
    """Per sample: GR, f_u, the verdict, the measured F_p and whether force and verdict agree."""
    d = ev.copy()
    d["suitable_b"] = d["suitable"].map(_as_bool)
    g = d.groupby("sample", sort=False)
    s = g.agg(GR=("GR", "mean"), f_u=("f_u", "median"), suitable_share=("suitable_b", "mean"),
              mean_N=("peak_force_N", "mean"), sd_N=("peak_force_N", "std"), n=("peak_force_N", "count"),
              n_rows=("GR", "size")).reset_index()
    s.loc[s["n"] < 2, "sd_N"] = np.nan
    verdict = s["suitable_share"] > 0.5
    frame = pd.DataFrame({
        "Sample": s["sample"].to_numpy(), "GR": s["GR"].to_numpy(), "f_u": whole(s["f_u"].to_numpy()),
        "Verdict": np.where(verdict, "suitable", "unsuitable"),
        "F_p mean [N]": s["mean_N"].to_numpy(), "F_p SD [N]": s["sd_N"].to_numpy(), "n": s["n"].to_numpy(),
    })
    if gr_min is not None and f_u_min is not None:
        rule = (s["GR"] >= gr_min - 1e-9) & (s["f_u"] >= f_u_min - 1e-9)
        frame["Verdict by derived rule"] = np.where(rule, "suitable", "unsuitable")
    if target_force_N is not None:
        holds = s["mean_N"] >= target_force_N - 1e-9
        frame["F_p ≥ F*"] = holds.to_numpy()
        frame["Agrees"] = (holds == verdict).to_numpy()
    return frame


def _as_bool(x: object) -> float:
    if isinstance(x, bool | np.bool_):
        return float(x)
    if isinstance(x, int | float | np.integer | np.floating):
        return float(x != 0) if np.isfinite(x) else np.nan
    if isinstance(x, str):
        t = x.strip().lower()
        if t in ("true", "1", "yes", "suitable"):
            return 1.0
        if t in ("false", "0", "no", "unsuitable"):
            return 0.0
    return np.nan


# map_wall -----------------------------------------------------------------------------------------

def map_frame(mp: pd.DataFrame) -> pd.DataFrame:
    """One row per handhold found on each trial's terrain map, in trial and handhold order."""
    d = mp.sort_values(["trial", "handhold"], kind="stable")
    return pd.DataFrame({
        "Trial": whole(d["trial"].to_numpy()), "Handhold": whole(d["handhold"].to_numpy()),
        "X [mm]": d["x_mm"].to_numpy(float), "Y [mm]": d["y_mm"].to_numpy(float), "Z [mm]": d["z_mm"].to_numpy(float),
        "GR": d["GR"].to_numpy(float), "f_u": whole(d["f_u"].to_numpy()),
        "Verdict": np.where(d["suitable"].map(_as_bool) > 0.5, "suitable", "unsuitable"),
        "Unobserved": whole(d["n_unobserved"].to_numpy()),
        "Views (min–max)": [f"{int(a)}–{int(b)}" for a, b in zip(d["views_min"], d["views_max"], strict=True)],
    }).reset_index(drop=True)


# grip state -------------------------------------------------------------------------------------

CASES = ("grasp_success", "grasp_fail", "release_success", "release_fail")
#: which side of which threshold each case must fall on, and the extreme of W that decides it
CASE_RULE = {"grasp_success": ("W_th_grasp", "above", "W_min"), "grasp_fail": ("W_th_grasp", "below", "W_max"),
             "release_success": ("W_th_release", "below", "W_max"), "release_fail": ("W_th_release", "above", "W_min")}


def grip_state_frame(gs: pd.DataFrame, thresholds: dict[str, float | None]) -> pd.DataFrame:
    """Per case: the extremes of W_n over its trials, the side of W_th it must be on, how many are."""
    g = gs.groupby("case", sort=False)
    s = g.agg(gripper=("gripper", "first"), n=("case", "size"), W_min=("W_min", "min"),
              W_max=("W_max", "max")).reset_index()
    order = {c: i for i, c in enumerate(CASES)}
    s = s.sort_values("case", key=lambda c: c.map(lambda x: order.get(x, len(order))), kind="stable")
    expected, correct = [], []
    for case in s["case"]:
        rule = CASE_RULE.get(case)
        if rule is None:
            expected.append("")
            correct.append("")
            continue
        name, side, col = rule
        sym = {"W_th_grasp": "W_th^grasp", "W_th_release": "W_th^release"}[name]
        expected.append(f"{'W > ' if side == 'above' else 'W < '}{sym} ({col})")
        th = thresholds.get(name)
        w = pd.to_numeric(gs.loc[gs["case"] == case, col], errors="coerce").dropna()
        if th is None or w.empty:
            correct.append("")
            continue
        ok = (w > th) if side == "above" else (w < th)
        correct.append(f"{int(ok.sum())}/{len(w)}")
    return pd.DataFrame({"Case": s["case"].to_numpy(), "Gripper": s["gripper"].to_numpy(), "n": s["n"].to_numpy(),
                         "W_min": s["W_min"].to_numpy(), "W_max": s["W_max"].to_numpy(), "Must be": expected,
                         "Decided right": correct})
