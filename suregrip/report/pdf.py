"""The PDF report: the same self-contained HTML page, laid out for A4 by weasyprint."""

from __future__ import annotations

import logging
from pathlib import Path


def _offline_fetcher():
    """A URL fetcher that serves data: URLs only, so rendering the PDF never reaches the network or other files."""
    import weasyprint

    if hasattr(weasyprint, "URLFetcher"):                      # weasyprint >= 66
        return weasyprint.URLFetcher(allowed_protocols={"data"})

    def fetch(url: str, *args, **kwargs):                        # older weasyprint: a plain function
        if not url.startswith("data:"):
            raise ValueError(f"the report must be self-contained; refusing to fetch {url}")
        return weasyprint.default_url_fetcher(url, *args, **kwargs)

    return fetch


def write_pdf(html: str, path: str | Path) -> Path:
    """Render `html` to a PDF at `path`; the page loads nothing external, so nothing is fetched."""
    import weasyprint  # imported here: it is slow to import and only the PDF needs it

    # weasyprint logs each CSS property it does not support (e.g. overflow-x) as a warning: keep the console quiet
    logging.getLogger("weasyprint").setLevel(logging.ERROR)
    logging.getLogger("fontTools").setLevel(logging.ERROR)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    weasyprint.HTML(string=html, url_fetcher=_offline_fetcher()).write_pdf(str(out))
    return out
