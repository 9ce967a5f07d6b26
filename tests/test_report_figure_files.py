"""Figure PDFs written together share font subsets, and each still embeds, as TrueType, the glyphs it draws."""

from __future__ import annotations

import io
import re
import zlib
from pathlib import Path

from fontTools.ttLib import TTFont

from suregrip.report.figure_style import Figure, new_figure, save_files
from suregrip.report.font_subsets import shared_font_subsets


def _figure(ident: str, text: str) -> Figure:
    fig = new_figure(3.5, 1.5)
    ax = fig.subplots()
    ax.set_title(text)
    ax.set_xlabel(r"time $t$ [s]")
    return Figure("table_i", text, None, mpl=fig, ident=ident, file_only=True)


def _embedded_glyphs(pdf: Path) -> set[str]:
    """Glyph names of the TrueType font programs (FontFile2 streams) embedded in a matplotlib PDF."""
    data = pdf.read_bytes()
    names: set[str] = set()
    for head, body in re.findall(rb"<<([^>]*?/Length1[^>]*?)>>\s*stream\r?\n(.*?)endstream", data, flags=re.S):
        font = TTFont(io.BytesIO(zlib.decompress(body) if b"FlateDecode" in head else body))
        names |= set(font.getGlyphOrder())
    return names


def test_figures_written_together_each_embed_their_own_glyphs(tmp_path):
    figures = [_figure("a", "Grip ABC"), _figure("b", "Hold XYZ"), _figure("c", "Grip ABC")]
    with shared_font_subsets():
        files = [p for f in figures for p in save_files(f, tmp_path)]
    assert sorted(p.name for p in files) == ["a.pdf", "a.svg", "b.pdf", "b.svg", "c.pdf", "c.svg"]
    glyphs = {p.stem: _embedded_glyphs(p) for p in files if p.suffix == ".pdf"}
    assert {"G", "A", "B", "C", "t"} <= glyphs["a"] and not {"X", "Y", "Z"} & glyphs["a"]
    assert {"H", "X", "Y", "Z", "t"} <= glyphs["b"] and not {"A", "B", "C"} & glyphs["b"]
    assert glyphs["c"] == glyphs["a"]
