"""Finding run folders on disk, without pandas (the catalogue starts fast because of it)."""

from __future__ import annotations

import os
import re
from pathlib import Path

MANIFEST = "manifest.json"     # the file that makes a folder a run folder (as in run_folder.py)

#: where `labrun peer` serves its devices by default, and the loopback a TCP peer binds: a rig pointing there
#: talks to a peer, not to hardware
PEER_PORT_PREFIXES = ("/tmp/suregrip/", "127.0.0.1", "localhost")
#: a rig file's `port:` or `host:` line naming such an address (for manifests older than `source: peer`); the
#: catalogue's SQL uses the same pattern, so the rule is written once
PEER_LINE_PATTERN = r"^\s*(?:port|host)\s*:\s*['\"]?(?:" + "|".join(re.escape(p) for p in PEER_PORT_PREFIXES) + ")"


def is_peer_address(where: str) -> bool:
    """A device port or host where `labrun peer` serves."""
    return where.startswith(PEER_PORT_PREFIXES)


def rig_text_names_peer(text: str) -> bool:
    """A rig file's text with a device on a peer's address."""
    return re.search(PEER_LINE_PATTERN, text, flags=re.M) is not None



def find_run_folders(root: Path) -> list[Path]:
    """Run folders at or under `root`, in sorted order; nothing inside a run folder is searched."""
    found: list[Path] = []
    for here, dirs, files in os.walk(root):
        if MANIFEST in files:
            found.append(Path(here))
            dirs.clear()
        else:
            dirs.sort()
    return sorted(found)
