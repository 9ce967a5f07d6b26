"""Write a report folder: report.html, report.pdf, latex/report.tex with tables/*.tex, figures/*.svg and *.pdf."""

from __future__ import annotations

from pathlib import Path

from suregrip.analysis.model import AnalysisResult
from suregrip.errors import InputError

FORMATS = frozenset({"html", "pdf", "tex"})


def write_report(result: AnalysisResult, out_dir: Path, formats: set[str] | frozenset[str] = FORMATS,
                 compare: AnalysisResult | None = None) -> dict[str, Path | list[Path]]:
    """Write the requested formats into out_dir (created); returns the paths by kind:
    html, pdf, report_tex (one each), tex (the table files), figures (.svg and .pdf)."""
    wanted = {f.strip().lower() for f in formats if f.strip()}
    unknown = wanted - FORMATS
    if unknown:
        raise InputError(f"report format(s) {', '.join(sorted(unknown))} unknown; "
                         f"choose from {', '.join(sorted(FORMATS))} (e.g. --format html,pdf,tex)")
    if not wanted:
        raise InputError("no report format given; choose from html, pdf, tex")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    from suregrip.report.figure_set import make_figures
    from suregrip.report.figure_style import save_files
    from suregrip.report.font_subsets import shared_font_subsets

    figures = make_figures(result, compare)
    written: dict[str, Path | list[Path]] = {}
    with shared_font_subsets():
        files = [p for f in figures for p in save_files(f, out / "figures")]
    if files:
        written["figures"] = files
    if wanted & {"html", "pdf"}:
        from suregrip.report.html import render_html

        html = render_html(result, compare, figures=figures)
        if "html" in wanted:
            p = out / "report.html"
            p.write_text(html, encoding="utf-8")
            written["html"] = p
        if "pdf" in wanted:
            from suregrip.report.pdf import write_pdf

            written["pdf"] = write_pdf(html, out / "report.pdf")
    if "tex" in wanted:
        from suregrip.report.latex_doc import report_tex
        from suregrip.report.tex import write_tex_tables

        written["tex"] = write_tex_tables(result, out / "tables")
        latex = out / "latex"
        latex.mkdir(exist_ok=True)
        doc = latex / "report.tex"
        doc.write_text(report_tex(result, latex, out / "tables", figures), encoding="ascii")
        written["report_tex"] = doc
    return written
