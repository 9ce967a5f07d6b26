"""Output paths, checked before any work is done: a folder to make or fill, or a file to write.

Each problem is an InputError naming the path, what is in the way and what to do (one line, exit 2), instead of
the OSError (or cv2.error) the write would raise after the work: a file where a folder has to be, a folder where
the file is to go, a folder that must exist and does not, a suffix nothing can write. Pure path checks below
every layer, so the CLI (before the work) and the report's picture writers use the same ones.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from suregrip.errors import InputError

#: what cv2.imwrite writes whatever the build; an --overlay names one of them in its error
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")


def _in_the_way(path: Path) -> Path | None:
    """The first of `path` and its folders (nearest first) that exists but is not a folder: a file, a broken link."""
    for p in (path, *path.parents):
        if os.path.lexists(p) and not p.is_dir():
            return p
    return None


def _nearest_existing(path: Path) -> Path:
    for p in (path, *path.parents):
        if p.is_dir():
            return p
    return Path.cwd()


def output_folder(path: Path, what: str) -> Path:
    """A folder a command makes (with its parents) or writes into: nothing on the way to it may be a file."""
    blocker = _in_the_way(path)
    if blocker == path:
        raise InputError(f"{path}: is a file, not a folder; give {what} a folder (new or existing) you can write to")
    if blocker is not None:
        raise InputError(f"{path}: {blocker} is a file, not a folder; give {what} a folder you can write to")
    base = _nearest_existing(path)
    if not os.access(base, os.W_OK | os.X_OK):
        raise InputError(f"{path}: cannot write in {base} (permission denied); give {what} a folder you can write to")
    return path


def output_file(path: Path, what: str, suffixes: Iterable[str] | None = None, kind: str = "file",
                make_folder: bool = True, example_suffix: str = "") -> Path:
    """A file a command writes: not a folder, with one of `suffixes` (a `kind` of file), in a folder that is one.

    `make_folder`: the command makes the file's folder when missing; else the folder must exist."""
    suffixes = tuple(suffixes) if suffixes is not None else None
    if path.is_dir():
        example = path / f"out{suffixes[0] if suffixes else example_suffix}"
        raise InputError(f"{path}: is a folder; give {what} the name of a {kind} to write (e.g. {example})")
    if suffixes is not None:
        if path.suffix.lower() not in suffixes:
            raise InputError(f"{path}: {what} is a {kind}; end its name in {', '.join(suffixes)}")
    folder = path.parent
    blocker = _in_the_way(folder)
    if blocker is not None:
        raise InputError(f"{path}: {blocker} is a file, not a folder; give {what} a path in a folder")
    if not make_folder and not folder.is_dir():
        raise InputError(f"{path}: folder {folder} does not exist; create it or give {what} a path in a folder "
                         "that exists")
    base = _nearest_existing(folder)
    if not os.access(base, os.W_OK | os.X_OK):
        raise InputError(f"{path}: cannot write in {base} (permission denied); give {what} a path you can write to")
    return path


def image_file(path: Path, what: str) -> Path:
    """A picture cv2 writes (PNG, JPEG, ...): the suffix must be one it has a writer for."""
    import cv2

    output_file(path, what, kind="picture", make_folder=False, example_suffix=".png")
    if not cv2.haveImageWriter(str(path)):
        raise InputError(f"{path}: {what} is an image; end its name in an image suffix cv2 writes "
                         f"({', '.join(IMAGE_SUFFIXES)})")
    return path
