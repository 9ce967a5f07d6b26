"""LaTeX tables (booktabs), one `.tex` file per printed table, to `\\input` into a paper or thesis.

Each file holds a bare `tabular` (the caption and label belong to the document that inputs it; report.tex
does, see latex_doc.py) and needs only `\\usepackage{booktabs}`. Column heads are real math
($\\theta_\\mathrm{s}$, $F_\\mathrm{p}$, $W_\\mathrm{th}^\\mathrm{grasp}$); cells are escaped and kept to
ASCII (°, ±, θ become math-mode commands), so the files compile with pdflatex and no inputenc settings.
"""

from __future__ import annotations

import re
import unicodedata
from pathlib import Path

import pandas as pd

from suregrip import __version__
from suregrip.analysis.model import AnalysisResult, TableResult
from suregrip.report.cells import format_frame, format_value, is_numeric_column
from suregrip.report.html import TABLE_ORDER, THRESHOLD_LABELS, THRESHOLD_ORDER, ordered_keys
from suregrip.report.shapes import Part
from suregrip.report.shapes import parts as shape_parts

_SPECIAL = {
    "\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_", "{": r"\{", "}": r"\}",
    "~": r"\textasciitilde{}", "^": r"\textasciicircum{}", "<": r"\textless{}", ">": r"\textgreater{}",
    "|": r"\textbar{}", "\n": " ", "\r": " ", "\t": " ",
}
_SYMBOLS = {
    "°": r"\ensuremath{^\circ}", "±": r"\ensuremath{\pm}", "×": r"\ensuremath{\times}", "−": r"\ensuremath{-}",
    "–": "--", "—": "---", "≤": r"\ensuremath{\leq}", "≥": r"\ensuremath{\geq}", "≈": r"\ensuremath{\approx}",
    "≠": r"\ensuremath{\neq}", "∞": r"\ensuremath{\infty}", "·": r"\ensuremath{\cdot}", "…": r"\ldots{}",
    "²": r"\ensuremath{^2}", "³": r"\ensuremath{^3}", "µ": r"\ensuremath{\mu}", "Δ": r"\ensuremath{\Delta}",
    "‘": "`", "’": "'", "“": "``", "”": "''", "\u00a0": "~", "→": r"\ensuremath{\rightarrow}",
    "√": r"\ensuremath{\surd}", "‖": r"\ensuremath{\|}", "Ω": r"\ensuremath{\Omega}", "Σ": r"\ensuremath{\Sigma}",
}
_GREEK = ("alpha beta gamma delta epsilon zeta eta theta iota kappa lambda mu nu xi omicron pi rho sigma tau "
          "upsilon phi chi psi omega").split()
for _i, _name in enumerate(_GREEK):
    _SYMBOLS.setdefault(chr(0x03B1 + _i + (1 if _i >= 17 else 0)), rf"\ensuremath{{\{_name}}}")  # skip final sigma
_SYMBOLS["ο"] = "o"            # omicron has no command
_SYMBOLS["ς"] = r"\ensuremath{\varsigma}"


def latex_escape(text: object) -> str:
    """Text as LaTeX that prints it literally: special characters escaped, symbols as commands, ASCII only."""
    out = []
    for ch in str(text):
        if ch in _SPECIAL:
            out.append(_SPECIAL[ch])
        elif ch in _SYMBOLS:
            out.append(_SYMBOLS[ch])
        elif ord(ch) < 128:
            out.append(ch if ch.isprintable() else " ")
        else:
            # accented letters lose their accent; anything else unknown becomes '?', never a broken document
            plain = unicodedata.normalize("NFKD", ch).encode("ascii", "ignore").decode("ascii")
            out.append("".join(_SPECIAL.get(c, c) for c in plain) if plain.strip() else "?")
    return "".join(out)


#: symbols of the papers as LaTeX math, longest first where one is the start of another
MATH_NAMES = {
    "θ_s,min": r"\theta_\mathrm{s,min}", "θ_s": r"\theta_\mathrm{s}", "θ_p": r"\theta_\mathrm{p}",
    "F_p,min": r"F_\mathrm{p,min}", "F_p": r"F_\mathrm{p}", "F*": r"F^{*}", "f_u,min": r"f_\mathrm{u,min}",
    "f_u": r"f_\mathrm{u}", "n_f": r"n_\mathrm{f}", "n_u": r"n_\mathrm{u}", "n_t": r"n_\mathrm{t}",
    "GR_min": r"\mathrm{GR}_\mathrm{min}", "W_th (grasp)": r"W_\mathrm{th}^\mathrm{grasp}",
    "W_th (release)": r"W_\mathrm{th}^\mathrm{release}", "W_th^grasp": r"W_\mathrm{th}^\mathrm{grasp}",
    "W_th^release": r"W_\mathrm{th}^\mathrm{release}", "W_min": r"W_\mathrm{min}", "W_max": r"W_\mathrm{max}",
    "X_W": r"X_\mathrm{W}", "Y_W": r"Y_\mathrm{W}", "Z_W": r"Z_\mathrm{W}", "u_l": r"u_\mathrm{l}",
    "v_l": r"v_\mathrm{l}", "u_r": r"u_\mathrm{r}", "v_r": r"v_\mathrm{r}", "μ_s": r"\mu_\mathrm{s}",
    "≥": r"\geq", "≤": r"\leq", "X": "X", "Y": "Y", "Z": "Z", "u": "u", "v": "v",
}
_MATH_RE = re.compile("|".join(re.escape(k) for k in sorted(MATH_NAMES, key=len, reverse=True)
                               if len(k) > 1 or k in "XYZuv"))
_UNIT_RE = re.compile(r"\s*\[([^\]]*)\]\s*$")


def _math_text(text: str) -> str:
    """Escaped text with the papers' symbols as math; a lone letter (X, u) only where it stands alone."""
    out, pos = [], 0
    for m in _MATH_RE.finditer(text):
        word = m.group(0)
        before = text[m.start() - 1] if m.start() else " "
        after = text[m.end()] if m.end() < len(text) else " "
        if len(word) == 1 and (before.isalnum() or after.isalnum() or after in "._"):
            continue
        out.append(latex_escape(text[pos:m.start()]))
        out.append(f"${MATH_NAMES[word]}$")
        pos = m.end()
    out.append(latex_escape(text[pos:]))
    s = "".join(out)
    return re.sub(r"\$\s*\$", " ", s)


def tex_header(column: object) -> str:
    """A column head as LaTeX: 'θ_s [°]' → '$\\theta_\\mathrm{s}$ [$^\\circ$]', 'θ_p = 30°' → math."""
    text = str(column)
    unit = ""
    m = _UNIT_RE.search(text)
    if m:
        unit = " [" + ("$^\\circ$" if m.group(1) == "°" else latex_escape(m.group(1))) + "]"
        text = text[:m.start()]
    eq = re.fullmatch(r"(θ_[sp]) = ([-\d.]+)°", text.strip())
    if eq:
        return f"${MATH_NAMES[eq.group(1)]} = {eq.group(2)}^\\circ$" + unit
    return _math_text(text) + unit


def _comment(text: str) -> str:
    return "% " + re.sub(r"\s+", " ", str(text)).strip()


def tabular(df: pd.DataFrame) -> str:
    """A DataFrame as a booktabs tabular: numbers right-aligned, text left-aligned, every cell escaped."""
    columns = [str(c) for c in df.columns]
    if not columns:
        return "\\begin{tabular}{l}\n\\toprule\nno data \\\\\n\\bottomrule\n\\end{tabular}\n"
    spec = "".join("r" if is_numeric_column(df.iloc[:, i]) else "l" for i in range(df.shape[1]))
    lines = [f"\\begin{{tabular}}{{{spec}}}", "\\toprule",
             " & ".join(tex_header(c) for c in columns) + " \\\\", "\\midrule"]
    rows = format_frame(df)
    if not rows:
        lines.append(f"\\multicolumn{{{len(columns)}}}{{l}}{{no data}} \\\\")
    numeric = [c == "r" for c in spec]
    for row in rows:
        cells = [latex_escape(v) for v in row]
        # a minus sign, not a hyphen, in front of a number
        cells = [r"\ensuremath{-}" + c[1:] if num and c[:1] == "-" and c[1:2].isdigit() else c
                 for c, num in zip(cells, numeric, strict=True)]
        lines.append(" & ".join(cells) + " \\\\")
    lines += ["\\bottomrule", "\\end{tabular}"]
    return "\n".join(lines) + "\n"


def table_tex(t: TableResult, part: Part | None = None) -> str:
    """One printed table's .tex: a comment header (title, notes, how to use it) and the tabular."""
    part = part or shape_parts(t)[0]
    head = [_comment(latex_escape(f"{t.key}{part.suffix}: {t.title}" + (f" ({part.caption})" if part.caption else ""))),
            _comment(f"generated by suregrip {__version__}; \\input{{}} it inside a table environment; "
                     "needs \\usepackage{booktabs}")]
    head += [_comment(latex_escape(f"note: {n}")) for n in t.notes]
    return "\n".join(head) + "\n" + tabular(part.frame)


def thresholds_frame(result: AnalysisResult) -> pd.DataFrame:
    """The derived thresholds beside the published values, each value printed on its own (3, not 3.00)."""
    rows = []
    for name in ordered_keys(result.thresholds.keys(), THRESHOLD_ORDER):
        th = result.thresholds[name]
        label, unit, _ = THRESHOLD_LABELS.get(name, (name, "", ""))
        interval = "[" + ", ".join(format_value(v) for v in th.interval) + "]" if th.interval else None
        value = "not determined" if th.undetermined else format_value(th.value, True)
        rows.append({"Threshold": label, "Unit": unit or "-", "Value": value,
                     "Interval": interval, "Published": format_value(th.published, True)})
    return pd.DataFrame(rows, columns=["Threshold", "Unit", "Value", "Interval", "Published"])


def thresholds_tex(result: AnalysisResult) -> str:
    """The thresholds table, symbols as math ($\\theta_\\mathrm{s,min}$, $W_\\mathrm{th}^\\mathrm{grasp}$)."""
    df = thresholds_frame(result)
    body = tabular(df)
    # the first column holds symbols: print them as math, not as escaped text
    for label in df["Threshold"]:
        body = body.replace(latex_escape(label) + " &", _math_text(label) + " &", 1)
    return _comment("thresholds: re-derived values and the papers' published ones") + "\n" + body


def file_name(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "_", key).strip("_") or "table"


def write_tex_tables(result: AnalysisResult, out_dir: str | Path) -> list[Path]:
    """Write one booktabs .tex per printed table (and thresholds.tex) into out_dir, in report order."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for key in ordered_keys(result.tables.keys(), TABLE_ORDER):
        t = result.tables[key]
        for part in shape_parts(t):
            p = out / f"{file_name(key)}{part.suffix}.tex"
            p.write_text(table_tex(t, part), encoding="ascii")
            paths.append(p)
    if result.thresholds:
        p = out / "thresholds.tex"
        p.write_text(thresholds_tex(result), encoding="ascii")
        paths.append(p)
    return paths
