"""One run's trials as a clean table: contract columns checked, units converted, failed, aborted and excluded
trials left out with a line saying so. Pure: RunData in, DataFrame out."""

from __future__ import annotations

import math

import pandas as pd

from suregrip.analysis.model import RunData
from suregrip.errors import InputError
from suregrip.store.columns import COLUMNS

REQUIRED = COLUMNS   # docs/contracts.md §4.4, shared with the runner that writes them
BASE = ["trial", "status"]
TEXT = {"surface", "fingers", "side", "sample", "case", "gripper", "suitable"}
STATUSES = ("ok", "failed", "aborted")

#: units a column may carry instead of the contract's, and the factor to the contract's unit
UNITS = {
    "N": {"kN": 1e3, "mN": 1e-3, "lbf": 4.4482216152605, "kgf": 9.80665, "gf": 9.80665e-3, "ozf": 0.27801385},
    "mm": {"m": 1e3, "cm": 10.0, "um": 1e-3, "in": 25.4},
    "deg": {"rad": 180.0 / math.pi},
}


def _unit_split(col: str) -> tuple[str, str] | None:
    for unit in UNITS:
        if col.endswith("_" + unit):
            return col[: -len(unit) - 1], unit
    return None


def _convert_units(run: RunData, df: pd.DataFrame, need: list[str], messages: list[str]) -> pd.DataFrame:
    """A required column spelt with another unit is converted if the unit is known, refused if not."""
    for col in need:
        if col in df.columns:
            continue
        split = _unit_split(col)
        if split is None:
            continue
        stem, unit = split
        if stem in df.columns:
            raise InputError(f"{run.path}: column {stem!r} has no unit; name it {col!r} (values in {unit})")
        others = [c for c in df.columns if c.startswith(stem + "_") and c != col]
        if not others:
            continue
        other = others[0]
        given = other[len(stem) + 1:]
        factor = UNITS[unit].get(given)
        if factor is None:
            known = ", ".join([unit, *UNITS[unit]])
            raise InputError(f"{run.path}: column {other!r} is in an unknown unit {given!r}; "
                             f"expected {col!r} (units known for it: {known})")
        df[col] = pd.to_numeric(df[other], errors="coerce") * factor
        messages.append(f"{run.path}: column {other!r} converted to {col!r} (× {factor:g})")
    return df


def clean_trials(run: RunData, messages: list[str], excluded: list[str] | None = None) -> pd.DataFrame | None:
    """The ok rows of one run, with numeric columns as numbers; failed and excluded trials are left out."""
    df = run.trials
    if run.procedure not in REQUIRED:
        messages.append(f"{run.path}: unknown procedure {run.procedure!r} (expected one of "
                        f"{', '.join(REQUIRED)}); left out")
        return None
    if df is None or df.shape[1] == 0:
        if not run.messages:
            messages.append(f"{run.path}: no trials; left out")
        return None
    df = df.copy()
    need = REQUIRED[run.procedure]
    df = _convert_units(run, df, need, messages)
    missing = [c for c in BASE + need if c not in df.columns]
    if missing:
        raise InputError(f"{run.path}: trials.csv lacks column(s) {', '.join(missing)} "
                         f"(a {run.procedure} run needs {', '.join(BASE + need)})")
    for c in need + ["trial"]:
        if c in TEXT:
            continue
        num = pd.to_numeric(df[c], errors="coerce")
        bad = num.isna() & df[c].notna()
        if bad.any():
            i = bad.idxmax()
            raise InputError(f"{run.path}: column {c!r} holds {df.at[i, c]!r} (trial {df.at[i, 'trial']}), "
                             f"not a number")
        df[c] = num
    status = df["status"].astype(object).where(df["status"].notna(), "").astype(str).str.strip().str.lower()
    unknown = sorted(set(status) - set(STATUSES))
    if unknown:
        n = int((~status.isin(STATUSES)).sum())
        messages.append(f"{run.path}: {n} row(s) with unknown status {', '.join(map(repr, unknown))} "
                        f"(expected ok, failed or aborted); left out")
    n_trials = int(df["trial"].nunique())
    bad_trials = df.loc[status.isin(("failed", "aborted")), "trial"].nunique()
    if bad_trials:
        messages.append(f"{run.path}: {bad_trials} of {n_trials} trial(s) failed or aborted; left out")
    ok = df[status == "ok"].copy()
    if run.excluded_trials:
        out = ok["trial"].isin(list(run.excluded_trials))
        for t in sorted(set(ok.loc[out, "trial"].astype(int))):
            (excluded if excluded is not None else messages).append(
                f"{run.path}: trial {t} excluded ({run.excluded_trials[t]})")
        ok = ok[~out]
    if ok.empty:
        messages.append(f"{run.path}: no ok trials ({n_trials} in the table); left out")
        return None
    ok["_run"] = str(run.path)
    return ok


def gripper_of(run: RunData) -> dict:
    g = run.manifest.get("gripper")
    return g if isinstance(g, dict) else {}


# threshold inputs -------------------------------------------------------------------------------

# the analysis -----------------------------------------------------------------------------------

def concat(parts: list[pd.DataFrame]) -> pd.DataFrame:
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def varying(df: pd.DataFrame, keys: list[str]) -> list[str]:
    return [k for k in keys if df[k].nunique(dropna=False) > 1]


def drop_incomplete(df: pd.DataFrame, cols: list[str], what: str, messages: list[str]) -> pd.DataFrame:
    bad = df[cols].isna().any(axis=1)
    if bad.any():
        for run, n in df.loc[bad, "_run"].value_counts(sort=False).items():
            messages.append(f"{run}: {n} ok row(s) without {' / '.join(cols)} left out of {what}")
    return df[~bad]
