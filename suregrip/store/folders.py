"""Finding run folders on disk, without pandas (the catalogue starts fast because of it)."""

from __future__ import annotations

import os
from pathlib import Path

MANIFEST = "manifest.json"     # the file that makes a folder a run folder (as in run_folder.py)

#: where `labrun peer` serves its devices by default, and the loopback a TCP peer binds: a rig pointing there
#: talks to a peer, not to hardware
PEER_PORT_PREFIXES = ("/tmp/suregrip/", "127.0.0.1", "localhost")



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
