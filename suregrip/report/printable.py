"""Text from run files as the report shows it: a control character (damaged bytes, an escape code pasted into a
note) becomes U+FFFD, the replacement character, which every font of the report draws and every reader sees."""

from __future__ import annotations

import re

#: C0 controls but tab and newline, DEL and the C1 controls: no font has a glyph for them, HTML and SVG forbid most
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")
REPLACEMENT = "\ufffd"


def printable(text: str) -> str:
    """`text` with each control character shown as U+FFFD."""
    return _CONTROL.sub(REPLACEMENT, text)
