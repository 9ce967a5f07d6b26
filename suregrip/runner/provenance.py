"""Where a run came from: software version, git commit and dirty flag, host, operator (cf. labscript)."""

from __future__ import annotations

import getpass
import hashlib
import platform
import subprocess
from pathlib import Path

from suregrip import __version__

PACKAGE_ROOT = Path(__file__).resolve().parents[2]


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=PACKAGE_ROOT, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


def software() -> dict:
    commit = _git("rev-parse", "HEAD")
    diff = _git("diff", "HEAD")
    return {
        "version": __version__,
        "git_commit": commit.strip() if commit else None,
        "git_dirty": bool(diff.strip()) if diff is not None else None,
        "git_diff_sha256": hashlib.sha256(diff.encode()).hexdigest() if diff else None,
        "python": platform.python_version(),
    }


def host() -> dict:
    try:
        user = getpass.getuser()
    except (KeyError, OSError):
        user = None
    return {"host": platform.node(), "user": user}
