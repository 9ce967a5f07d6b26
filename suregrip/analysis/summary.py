"""Quick summaries of one run's trials.csv, for the console at the end of a run (pure: DataFrames)."""

from __future__ import annotations

import pandas as pd


def ok_trials(df: pd.DataFrame) -> pd.DataFrame:
    return df[df["status"] == "ok"] if "status" in df.columns else df


def table_i(df: pd.DataFrame) -> pd.DataFrame:
    """Peak pull force by surface inclination x pull angle: mean, SD and n (paper Table I gives means)."""
    ok = ok_trials(df).dropna(subset=["peak_force_N"])
    g = ok.groupby(["surface_incline_deg", "pull_angle_deg"])["peak_force_N"]
    return g.agg(mean_N="mean", sd_N="std", n="count").reset_index()


def table_i_wide(df: pd.DataFrame) -> pd.DataFrame:
    """Table I's layout: one row per inclination, one column per pull angle, 'mean ± SD (n)' in N; a cell of
    one trial is 'mean (1)' (the SD of one sample is undefined), as in the report (report.shapes.mean_sd_n)."""
    t = table_i(df)
    t["cell"] = [f"{m:.2f} ± {s:.2f} ({n})" if n >= 2 and pd.notna(s) else f"{m:.2f} ({n})"
                 for m, s, n in zip(t.mean_N, t.sd_N, t.n, strict=True)]
    wide = t.pivot(index="surface_incline_deg", columns="pull_angle_deg", values="cell")
    wide.columns = [f"θ_p = {c}°" for c in wide.columns]
    return wide.reset_index().rename(columns={"surface_incline_deg": "θ_s [°]"})


def by_group(df: pd.DataFrame, keys: list[str], values: list[str]) -> pd.DataFrame:
    """Mean of `values` per group of `keys`, with the number of trials."""
    ok = ok_trials(df)
    out = ok.groupby(keys)[values].mean().reset_index()
    out["n"] = ok.groupby(keys).size().to_numpy()
    return out


def run_summary(kind: str, df: pd.DataFrame) -> tuple[str, pd.DataFrame]:
    """A title and the table that says most about a run of this procedure kind."""
    if kind == "pull" and df["fingers"].nunique() > 1:
        return "Pull force per finger set (cf. Table II)", by_group(df, ["fingers", "n_f", "n_u"], ["peak_force_N"])
    if kind == "pull":
        return "Mean pull force F_p [N] by inclination θ_s and pull angle θ_p (cf. Table I)", table_i_wide(df)
    if kind == "detect":
        return "Handhold positions (cf. Table III)", by_group(
            df, ["handhold"], ["x_mm", "y_mm", "z_mm", "gt_x_mm", "gt_y_mm", "gt_z_mm"])
    if kind == "slope":
        return "Contacts and slopes per plane (cf. Table IV)", by_group(
            df, ["plane", "side"], ["u_mm", "v_mm", "slope_deg", "cad_u_mm", "cad_v_mm"])
    if kind == "evaluate":
        return "Sample evaluation (cf. Sec. V-D)", by_group(df, ["sample"], ["GR", "f_u", "peak_force_N"])
    if kind == "grip_state":
        ok = ok_trials(df)
        table = ok.groupby(["case", "gripper"]).agg(
            W_min=("W_min", "min"), W_max=("W_max", "max"), n=("trial", "count")).reset_index()
        if "decision" in ok.columns:        # live runs decide each trial; imports and old runs may not
            right = (ok["decision"] == ok["case"]).groupby([ok["case"], ok["gripper"]]).sum()
            table["decided_right"] = [int(right.get((c, g), 0)) for c, g in zip(table["case"], table["gripper"],
                                                                                  strict=True)]
        return "Grip-state W extremes per case", table
    if kind == "map":
        return "Handholds on the terrain map", by_group(
            df, ["handhold"], ["x_mm", "y_mm", "z_mm", "GR", "f_u", "n_unobserved", "views_min"])
    return kind, df
