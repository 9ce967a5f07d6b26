"""Tables in the papers' shapes: Table I as θ_s rows × θ_p columns of "mean ± SD (n)", Table IV in three parts.

The analysis keeps each table in long form (one row per key, as the comparison joins them); this is the
layout a reader of the paper expects, shared by the HTML, the PDF and the LaTeX.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

from suregrip.analysis.model import TableResult
from suregrip.report.cells import is_missing

TABLE_I_LONG = ("θ_s [°]", "θ_p [°]", "F_p mean [N]", "F_p SD [N]", "n")
#: Table IV's 23 columns as three tables of at most 11 (each fits a portrait page)
TABLE_IV_PARTS = (
    ("positions", "contact positions (u, v) and their CAD values",
     ("Plane", "u_l [mm]", "v_l [mm]", "u_r [mm]", "v_r [mm]", "CAD u_l [mm]", "CAD v_l [mm]", "CAD u_r [mm]",
      "CAD v_r [mm]", "n")),
    ("slopes", "distances from O and slopes",
     ("Plane", "Dist. L [mm]", "CAD dist. L [mm]", "Dist. R [mm]", "CAD dist. R [mm]", "Slope L [°]",
      "Slope R [°]", "True slope [°]")),
    ("errors", "errors",
     ("Plane", "Pos. error L [mm]", "Pos. error R [mm]", "2-D error L [mm]", "2-D error R [mm]",
      "Slope error L [°]", "Slope error R [°]")),
)


@dataclass
class Part:
    """One printed table: a suffix for its file name ('' for the first), a caption addition and its frame."""

    suffix: str
    caption: str
    frame: pd.DataFrame


def mean_sd_n(mean: object, sd: object, n: object) -> str:
    """'11.75 ± 0.80 (4)'; without an SD (one trial, or published means only) '11.75 (1)': the SD of one
    sample is undefined, never '± 0.00', whatever the frame holds for it."""
    if is_missing(mean):
        return "–"
    count = "" if is_missing(n) else f" ({int(n)})"
    if is_missing(sd) or not math.isfinite(float(sd)) or (not is_missing(n) and int(n) < 2):
        return f"{float(mean):.2f}{count}"
    return f"{float(mean):.2f} ± {float(sd):.2f}{count}"


def table_i_matrix(frame: pd.DataFrame) -> pd.DataFrame | None:
    """θ_s rows × θ_p columns of mean ± SD (n), extra factor columns (surface, fingers) kept in front."""
    if not set(TABLE_I_LONG) <= set(frame.columns) or frame.empty:
        return None
    extra = [c for c in frame.columns if c not in TABLE_I_LONG]
    d = frame.assign(_cell=[mean_sd_n(m, s, n) for m, s, n in
                            zip(frame["F_p mean [N]"], frame["F_p SD [N]"], frame["n"], strict=True)])
    wide = d.pivot_table(index=[*extra, "θ_s [°]"], columns="θ_p [°]", values="_cell", aggfunc="first")
    wide = wide.reindex(columns=sorted(wide.columns, key=float))
    wide.columns = [f"θ_p = {float(c):g}°" for c in wide.columns]
    wide = wide.reset_index()
    return wide.fillna("–")


def parts(t: TableResult) -> list[Part]:
    """The table as the paper prints it (one part for most tables)."""
    df = t.frame if isinstance(t.frame, pd.DataFrame) else pd.DataFrame()
    if t.key == "table_i":
        m = table_i_matrix(df)
        if m is not None:
            return [Part("", "mean ± SD (n) in N", m)]
    if t.key == "table_iv" and {"Plane", "Slope L [°]"} <= set(df.columns):
        out = []
        for i, (suffix, caption, cols) in enumerate(TABLE_IV_PARTS):
            present = [c for c in cols if c in df.columns]
            part = df[present]
            if suffix != "errors":                        # the 'mean' row holds errors only
                part = part[part["Plane"].astype(str) != "mean"]
            out.append(Part("" if i == 0 else "_" + suffix, caption, part.reset_index(drop=True)))
        return out
    return [Part("", "", df)]
