"""A table beside its published or earlier version, joined on the table's key columns, never on row position.

Only measured quantities get a difference; counts (`n`) are shown side by side, and descriptive columns
(ground truth, CAD values, n_f) only say whether they differ. A difference is relative only where the
reference is clearly away from zero; near zero it stays absolute, so 0.02 → 0.45 is "+0.43", not "+2061 %".
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from suregrip.analysis.model import AnalysisResult, TableResult
from suregrip.report.cells import format_value, integral_column, is_missing, is_numeric_column, numeric

MAX_COMPARE_COLUMNS = 7      # value columns per compared table; a wider one is split, keys repeated
RELATIVE_FLAG = 0.10         # a measured value that moved by more than this share is highlighted
NEAR_ZERO_SHARE = 0.05       # a reference below this share of its column's largest magnitude is "near zero"
COUNT_COLUMNS = ("n",)       # shown, never compared
POSITION_COLUMNS = ("No.",)  # row numbers: neither a key nor a value


def _key_like(series: pd.Series) -> bool:
    """A column that can identify rows: text, integers, booleans, or floats that are all whole numbers."""
    if pd.api.types.is_float_dtype(series):
        return not series.isna().any() and integral_column(series)
    if series.isna().any():
        return False
    # text that reads as a measured number ('11.75 ± 0.8 (4)', '±1.87') is a value, not a key
    return not any(numeric(v) is not None and re.search(r"[.±]", str(v)) for v in series)


def _key_text(value: object) -> str:
    v = numeric(value) if isinstance(value, int | float | np.integer | np.floating) else None
    if v is not None and float(v).is_integer():
        return str(int(v))
    return str(value).strip()


def key_columns(a: pd.DataFrame, b: pd.DataFrame) -> list[str] | None:
    """For tables that declare no keys: the shortest run of leading key-like columns (row numbers and counts
    skipped) shared by both frames that identifies each row in both."""
    prefix: list[str] = []
    for col in a.columns:
        if col in POSITION_COLUMNS:
            continue
        if col in COUNT_COLUMNS or col not in b.columns or not _key_like(a[col]) or not _key_like(b[col]):
            break
        prefix.append(col)
        if _unique(a, prefix) and _unique(b, prefix):
            return prefix
    return None


def _unique(df: pd.DataFrame, keys: list[str]) -> bool:
    return not df[keys].map(_key_text).duplicated().any() if len(df) else True


@dataclass
class CompareCell:
    """One cell of a compared table: the new value, the earlier one and their difference."""

    new: str
    old: str | None = None
    delta: str | None = None
    flag: str = ""             # "", "changed", "big", "new", "gone", "differs" (descriptive), "count"
    numeric: bool = False


@dataclass
class CompareTable:
    """A table beside its earlier version, joined row by row on its key columns."""

    key: str
    title: str
    aligned: bool
    keys: list[str] = field(default_factory=list)
    columns: list[str] = field(default_factory=list)
    numeric: list[bool] = field(default_factory=list)       # per value column: right-aligned
    measured: list[bool] = field(default_factory=list)      # per value column: differences shown
    rows: list[list[CompareCell]] = field(default_factory=list)
    note: str | None = None
    n_changed: int = 0
    n_only_new: int = 0      # rows of this report with no partner in the comparison
    n_only_old: int = 0      # rows of the comparison with no partner here

    @property
    def chunks(self) -> list[list[int]]:
        """Value columns in groups of MAX_COMPARE_COLUMNS, so a wide comparison fits a page."""
        idx = list(range(len(self.columns)))
        return [idx[i:i + MAX_COMPARE_COLUMNS] for i in range(0, len(idx), MAX_COMPARE_COLUMNS)] or [[]]


def delta(new: object, old: object, scale: float | None = None) -> tuple[str | None, str]:
    """new − old as text and a flag (changed, big, new, gone); relative only if |old| is not near zero.

    `scale` is the largest magnitude of the reference column: |old| below NEAR_ZERO_SHARE of it is near zero.
    """
    if is_missing(old) and not is_missing(new):
        return None, "new"
    if is_missing(new) and not is_missing(old):
        return None, "gone"
    a, b = numeric(new), numeric(old)
    if a is None or b is None:
        same = format_value(new) == format_value(old)
        return (None if same else "changed"), ("" if same else "changed")
    d = a - b
    if abs(d) < 1e-9:
        return "=", ""
    ref = abs(b) if scale is None else max(abs(scale), abs(b))
    near_zero = abs(b) < 1e-9 or abs(b) < NEAR_ZERO_SHARE * ref
    text = f"{d:+.2f}"
    if near_zero:
        big = ref > 0 and abs(d) > RELATIVE_FLAG * ref
    else:
        pct = d / abs(b) * 100
        text += f" ({pct:+.{1 if abs(pct) < 10 else 0}f} %)"
        big = abs(pct) > RELATIVE_FLAG * 100
    return text.replace("-", "−"), ("big" if big else "changed")


def _scale(series: pd.Series) -> float:
    vals = [v for v in (numeric(x) for x in series) if v is not None]
    return max((abs(v) for v in vals), default=0.0)


def _measured_columns(t: TableResult, values: list[str]) -> set[str]:
    if t.measured is not None:
        return set(t.measured)
    # undeclared: every numeric column but counts
    return {c for c in values if c not in COUNT_COLUMNS and is_numeric_column(t.frame[c])}


def compare_table(key: str, new: TableResult | None, old: TableResult | None) -> CompareTable:
    """The two versions of one table, joined on the keys the table declares (else inferred)."""
    title = (new or old).title if (new or old) else key
    if new is None or old is None:
        which = "this report" if old is None else "the comparison"
        return CompareTable(key, title, False, note=f"Only {'in ' + which}; nothing to compare.")
    a, b = new.frame, old.frame
    if new.keys:
        keys = [k for k in new.keys if k in a.columns and k in b.columns]
        lacking = [k for k in new.keys if k not in keys]
        if not keys or not _unique(a, keys) or not _unique(b, keys):
            return CompareTable(key, title, False, note=(
                "The tables cannot be joined on " + ", ".join(new.keys)
                + (f" ({', '.join(lacking)} missing from one of them)" if lacking else " (a key repeats)")
                + "; they are not compared cell by cell."))
    else:
        keys = key_columns(a, b)
        if not keys:
            return CompareTable(key, title, False,
                                note="The tables share no key columns that identify their rows; they are not "
                                     "compared cell by cell (see the comparison's own tables).")
    skip = set(keys) | set(POSITION_COLUMNS)
    values = [c for c in a.columns if c not in skip and c in b.columns]
    values += [c for c in a.columns if c not in skip and c not in b.columns]
    measured = _measured_columns(new, values)
    out = CompareTable(key, title, True, keys=list(keys), columns=values,
                       numeric=[is_numeric_column(a[c]) for c in values], measured=[c in measured for c in values])
    ia = {c: integral_column(a[c]) for c in a.columns}
    ib = {c: integral_column(b[c]) for c in b.columns}
    scales = {c: _scale(b[c]) for c in values if c in b.columns}
    index_b = {tuple(_key_text(v) for v in row): j for j, row in enumerate(b[keys].itertuples(index=False))}
    seen: set[int] = set()
    for i, row in enumerate(a[keys].itertuples(index=False)):
        j = index_b.get(tuple(_key_text(v) for v in row))
        cells = [CompareCell(format_value(v, ia[c]), flag="" if j is not None else "new")
                 for c, v in zip(keys, row, strict=True)]
        for col in values:
            nv = a[col].iloc[i]
            cell = CompareCell(format_value(nv, ia[col]), numeric=numeric(nv) is not None)
            if j is None or col not in b.columns:
                cell.flag = "new"
            else:
                ov = b[col].iloc[j]
                cell.old = format_value(ov, ib[col])
                cell.numeric = cell.numeric or numeric(ov) is not None
                if col in COUNT_COLUMNS:
                    cell.flag = "count"
                elif col in measured:
                    cell.delta, cell.flag = delta(nv, ov, scales.get(col))
                    out.n_changed += cell.flag in ("changed", "big")
                else:
                    cell.flag = "" if _same(nv, ov) else "differs"
            cells.append(cell)
        if j is None:
            out.n_only_new += 1
        else:
            seen.add(j)
        out.rows.append(cells)
    for j in range(len(b)):
        if j in seen:
            continue
        out.n_only_old += 1
        cells = [CompareCell(format_value(b[c].iloc[j], ib[c]), flag="gone") for c in keys]
        for col in values:
            ov = b[col].iloc[j] if col in b.columns else None
            cells.append(CompareCell("–", old=format_value(ov, ib.get(col, False)), flag="gone"))
        out.rows.append(cells)
    return out


@dataclass
class CompareThreshold:
    name: str
    label: str
    new: str
    old: str
    delta: str | None
    flag: str


def compare_thresholds(new: AnalysisResult, old: AnalysisResult, labels: dict[str, tuple[str, str, str]],
                       order: tuple[str, ...]) -> list[CompareThreshold]:
    """Every threshold of either result beside the other's value, with the difference."""
    names = [k for k in order if k in new.thresholds or k in old.thresholds]
    names += sorted((set(new.thresholds) | set(old.thresholds)) - set(names))
    out = []
    for name in names:
        a = new.thresholds.get(name)
        b = old.thresholds.get(name)
        av = a.value if a is not None else None
        bv = b.value if b is not None else None
        d, flag = delta(av, bv) if not (is_missing(av) and is_missing(bv)) else (None, "")
        d = {"new": "only in this report", "gone": "only in the comparison"}.get(flag, d)
        out.append(CompareThreshold(name, labels.get(name, (name, "", ""))[0], format_value(av, True),
                                    format_value(bv, True), d, flag))
    return out


def _same(a: object, b: object) -> bool:
    """Equal as numbers where both are numbers (3 and 3.00), else as printed text."""
    x, y = numeric(a), numeric(b)
    if x is not None and y is not None:
        return math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-9)
    return is_missing(a) == is_missing(b) and format_value(a) == format_value(b)
