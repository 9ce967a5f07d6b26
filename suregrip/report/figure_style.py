"""The paper style every report figure shares, and turning a figure into inline SVG and into files.

Serif text with mathtext symbols ($F_\\mathrm{p}$, $\\theta_\\mathrm{s}$), sized for a 3.5-inch column or a
7.16-inch page, and the Okabe–Ito palette (distinguishable with the common colour-vision deficiencies).
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib
from matplotlib.figure import Figure as MplFigure

from suregrip.report.printable import printable

COLUMN_IN = 3.5              # one column of a two-column paper
PAGE_IN = 7.16               # the full text width of the same page
#: Okabe & Ito (2008), "Color universal design": black first, then orange, sky blue, green, yellow, blue, ...
OKABE_ITO = ("#000000", "#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7")
SEQUENTIAL = "cividis"       # perceptually uniform and colour-blind safe

RC = {
    "font.family": "serif",
    "font.serif": ["DejaVu Serif", "Times New Roman", "Times"],
    "mathtext.fontset": "dejavuserif",
    "font.size": 8.0,
    "axes.titlesize": 8.5,
    "axes.labelsize": 8.0,
    "xtick.labelsize": 7.0,
    "ytick.labelsize": 7.0,
    "legend.fontsize": 6.5,
    "legend.framealpha": 0.85,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "lines.linewidth": 1.0,
    "axes.linewidth": 0.6,
    "axes.prop_cycle": matplotlib.cycler(color=list(OKABE_ITO[1:]) + [OKABE_ITO[0]]),
    "svg.hashsalt": "suregrip",   # deterministic ids, so the same data gives the same report
    "pdf.fonttype": 42,           # TrueType in the PDF: journals accept it, text stays text
}
#: the .svg files and the page's copy of them: text as paths (looks the same everywhere, drawn once for both)
FILE_RC = {**RC, "svg.fonttype": "path"}

# mathtext labels used across figures
F_P = r"$F_\mathrm{p}$"
THETA_S = r"$\theta_\mathrm{s}$"
THETA_P = r"$\theta_\mathrm{p}$"
F_STAR = r"$F^{*}$"
F_P_MIN = r"$F_\mathrm{p,min}$"
THETA_S_MIN = r"$\theta_\mathrm{s,min}$"
F_U = r"$f_\mathrm{u}$"
W_N = r"$W_n$"
W_TH = r"$W_\mathrm{th}$"


@dataclass
class Figure:
    """One report figure: the matplotlib figure (kept to write files), its inline SVG, or why it is missing."""

    key: str                 # table key it illustrates (table_i ...), "detection", "map" or "force"
    title: str
    svg: str | None          # inline <svg>...</svg> cut from svg_file, None when the data is absent
    note: str | None = None  # caption, or the reason the figure is left out
    ident: str = ""          # unique within the report (an HTML id and the file stem)
    name: str = ""           # the file stem's base when it is not the key (force_table_i drawn in table_i)
    mpl: MplFigure | None = field(default=None, repr=False)
    files: list[Path] = field(default_factory=list)      # the .svg and .pdf written by save_files
    file_only: bool = False  # written to figures/ for a paper, not drawn in the page (one per factor cell)
    svg_file: bytes | None = field(default=None, repr=False)   # figures/<ident>.svg, drawn once for file and page


def txt(value: object) -> str:
    """Data text for matplotlib with '$' escaped, so a sample name never switches on mathtext, and control
    characters shown as U+FFFD (report.printable)."""
    return printable(str(value)).replace("$", r"\$")


def new_figure(width_in: float, height_in: float) -> MplFigure:
    """A matplotlib Figure outside pyplot (no global state, no GUI backend)."""
    return MplFigure(figsize=(width_in, height_in), layout="constrained")


def keep_layout(fig: MplFigure) -> None:
    """Keep the constrained layout the first save computed: later saves of the figure (SVG, PDF, the page's copy)
    draw once each instead of drawing twice (layout, then output), and every format has the same layout."""
    with matplotlib.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
        fig.set_layout_engine(None)


_ID_RE = re.compile(r'\bid="([^"]+)"')


def svg_bytes(fig: MplFigure) -> bytes:
    """The figure as an .svg file (paper style, text as paths); its layout is kept for the figure's later saves."""
    buf = io.BytesIO()
    with matplotlib.rc_context(FILE_RC):
        fig.savefig(buf, format="svg", metadata={"Date": None})
    keep_layout(fig)
    return buf.getvalue()


def drawn(key: str, title: str, fig: MplFigure, prefix: str, note: str | None = None) -> Figure:
    """A page figure drawn once as SVG: figures/<ident>.svg and the page's inline copy are the same drawing."""
    data = svg_bytes(fig)
    return Figure(key, title, inline_svg(data.decode("utf-8"), prefix), note, mpl=fig, svg_file=data)


def inline_svg(svg: str, prefix: str) -> str:
    """An .svg file's text as an inline <svg>: no XML prolog, DOCTYPE, metadata or global style, ids made unique."""
    s = svg[svg.index("<svg"):]
    s = re.sub(r"<metadata>.*?</metadata>\s*", "", s, flags=re.S)
    s = re.sub(r'<style type="text/css">.*?</style>\s*', "", s, flags=re.S)
    ids = set(_ID_RE.findall(s))
    if ids:
        # every id of this figure, and every reference to one, gets the figure's prefix: several figures share a page
        s = _ID_RE.sub(lambda m: f'id="{prefix}-{m.group(1)}"', s)
        s = re.sub(r'((?:xlink:)?href="#|url\(#)([^")]+)',
                   lambda m: m.group(1) + (f"{prefix}-{m.group(2)}" if m.group(2) in ids else m.group(2)), s)
    m = re.search(r'<svg[^>]*\bwidth="([\d.]+)pt"', s)
    max_px = float(m.group(1)) * 4 / 3 * 1.5 if m else 860.0
    s = s.replace("<svg ", f'<svg class="figure-svg" role="img" aria-label="{prefix}" '
                           f'style="max-width: {max_px:.0f}px" ', 1)
    return s


def save_files(figure: Figure, out_dir: Path) -> list[Path]:
    """Write the figure as OUT/<ident>.svg (the page's drawing, if it has one) and .pdf (TrueType fonts embedded);
    nothing for an absent figure."""
    if figure.mpl is None:
        return []
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = re.sub(r"[^A-Za-z0-9_-]+", "_", figure.ident or figure.key)
    svg, pdf = out_dir / f"{stem}.svg", out_dir / f"{stem}.pdf"
    svg.write_bytes(figure.svg_file or svg_bytes(figure.mpl))
    with matplotlib.rc_context(FILE_RC):
        figure.mpl.savefig(pdf, format="pdf", metadata={"CreationDate": None})
    figure.files = [svg, pdf]
    return figure.files
