"""Cells as people read them: one number format per column, whole numbers without decimals, – when missing.

Shared by the HTML, PDF and LaTeX writers so that a value prints the same in each.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd

_NUMBER_RE = re.compile(r"^\s*±?\s*([-+−]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)\s*(?:±.*|\(.*\)|%)?\s*$")


def is_missing(value: object) -> bool:
    """True for None, NaN and pandas' NA, which all print as a dash."""
    if value is None or value is pd.NA or value is pd.NaT:
        return True
    try:
        return bool(isinstance(value, float | np.floating) and math.isnan(value))
    except TypeError:
        return False


def format_value(value: object, integral: bool = False) -> str:
    """A cell as people read it: floats to two decimals (whole if the column is), yes/no, – when missing."""
    if is_missing(value):
        return "–"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        v = float(value)
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        if integral and v.is_integer():
            return str(int(v))
        return f"{v:.2f}" if abs(v) < 1000 else f"{v:.1f}"
    if isinstance(value, tuple | list):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return str(value)


def integral_column(series: pd.Series) -> bool:
    """A float column whose values are all whole numbers (an inclination, a count) prints without decimals."""
    if not pd.api.types.is_float_dtype(series):
        return False
    vals = series.dropna().to_numpy(float)
    vals = vals[np.isfinite(vals)]
    return bool(len(vals)) and bool(np.all(vals == np.round(vals)))


def format_column(series: pd.Series) -> list[str]:
    """Every cell of a column, formatted alike."""
    integral = integral_column(series)
    return [format_value(v, integral) for v in series]


def format_frame(df: pd.DataFrame, max_rows: int | None = None) -> list[list[str]]:
    """A DataFrame as rows of strings, column by column so that a column's numbers share one format."""
    head = df if max_rows is None else df.head(max_rows)
    cols = [format_column(head.iloc[:, i]) for i in range(head.shape[1])]
    return [list(r) for r in zip(*cols, strict=True)] if cols else [[] for _ in range(len(head))]


def numeric(value: object) -> float | None:
    """The number a cell holds (also '11.75 ± 0.8 (4)' or '±1.87'), or None for text and missing values."""
    if is_missing(value) or isinstance(value, bool | np.bool_):
        return None
    if isinstance(value, int | float | np.integer | np.floating):
        v = float(value)
        return v if math.isfinite(v) else None
    m = _NUMBER_RE.match(str(value))
    return float(m.group(1).replace("−", "-")) if m else None


def is_numeric_column(series: pd.Series) -> bool:
    """A column to right-align: numbers, or text that reads as numbers everywhere it is given."""
    if pd.api.types.is_bool_dtype(series):
        return False
    if pd.api.types.is_numeric_dtype(series):
        return True
    vals = [v for v in series if not is_missing(v)]
    return bool(vals) and all(numeric(v) is not None for v in vals)


