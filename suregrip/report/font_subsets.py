"""One TrueType subset per (font, glyphs) while a report writes its figure PDFs.

matplotlib embeds fonts as Type 42 (pdf.fonttype 42) by subsetting the font file with fontTools for every PDF it
writes, about 0.1 s a font; a report's figures (one per factor cell of the force traces, ...) mostly use the same
glyphs, so most of those subsets are the same. `shared_font_subsets` makes each distinct subset once and hands
matplotlib a fresh copy of it; the fonts are still subset, embedded and TrueType.
"""

from __future__ import annotations

import io
from collections.abc import Iterable, Iterator
from contextlib import contextmanager

import matplotlib
from fontTools.ttLib import TTFont
from matplotlib.backends import _backend_pdf_ps

#: the matplotlib series whose private get_glyphs_subset(fontfile, glyphs) -> SubsetResults(font, map) this
#: was written against (the lock's); any other release subsets as it always does
MATPLOTLIB_SERIES = "3.11."


def _supported() -> bool:
    """The lock's matplotlib, with the private names this relies on."""
    return matplotlib.__version__.startswith(MATPLOTLIB_SERIES) and all(
        hasattr(_backend_pdf_ps, name) for name in ("get_glyphs_subset", "SubsetResults", "font_as_file"))


@contextmanager
def shared_font_subsets() -> Iterator[None]:
    """While active, matplotlib's PDF backend makes each distinct font subset once (another matplotlib: as it does)."""
    if not _supported():
        yield
        return
    original = _backend_pdf_ps.get_glyphs_subset
    made: dict[tuple, tuple[bytes, dict]] = {}

    @contextmanager
    def subset(fontfile, glyphs: Iterable[int]):
        key = (fontfile, frozenset(glyphs))
        if key not in made:
            with original(fontfile, key[1]) as result:
                made[key] = (_backend_pdf_ps.font_as_file(result.font).getvalue(), dict(result.glyph_index_map))
        data, index_map = made[key]
        with TTFont(io.BytesIO(data)) as font:
            yield _backend_pdf_ps.SubsetResults(font, dict(index_map))

    _backend_pdf_ps.get_glyphs_subset = subset
    try:
        yield
    finally:
        _backend_pdf_ps.get_glyphs_subset = original
