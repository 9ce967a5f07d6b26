"""Errors while a command writes (a full disk, a quota, a read-only or lost mount), after the checks of output_paths.

`writing` turns the OSError of a command's write into one InputError line naming the file, what happened and
what to do; `named_stdout` gives standard output a name, so `labrun ... > FILE` on a full disk is one line too.
An OSError that is not the write's (another file, read inside the block) goes on as it is. A run has its own
handling (runner.run._storage_errors: the run stays resumable).
"""

from __future__ import annotations

import contextlib
import errno
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TextIO

from suregrip.errors import InputError

#: what only a write raises: the disk is full, the quota used up, the file too big, the mount read-only
WRITE_ONLY_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS}
#: a write's error on a file object (its write or close) carries no file name: these kinds are the write's
_UNNAMED_WRITE_ERRNOS = WRITE_ONLY_ERRNOS | {errno.EACCES, errno.EPERM, errno.EIO}

#: the name standard output's errors carry (named_stdout)
STDOUT = "standard output"


def what_to_do(exc: OSError, flag: str | None = None, again: str = "run it again") -> str:
    """The remedy for a write that failed with `exc`, and the other way out: give `flag` another path, or
    else do `again` once the remedy is done."""
    first = {errno.ENOSPC: "free space on that disk", errno.EDQUOT: "free space within your disk quota",
             errno.EFBIG: "the file is too large for that file system",
             errno.EROFS: "that disk is mounted read-only", errno.EACCES: "make that folder writable",
             errno.EPERM: "make that folder writable"}.get(exc.errno, "check that disk")
    if flag is None:
        return f"{first}, then {again}"
    elsewhere = "on another disk" if exc.errno in WRITE_ONLY_ERRNOS else "in another folder"
    return f"{first}, or give {flag} a path {elsewhere}"


def write_failure(exc: OSError, path: str | Path, what: str, flag: str | None = None,
                  again: str = "run it again") -> str:
    """One line: the file (the OSError's own when it names one), what happened and what to do."""
    where = exc.filename if isinstance(exc.filename, str) and exc.filename else path
    return f"{where}: could not write {what} ({exc.strerror or exc}); {what_to_do(exc, flag, again)}"


def _is_ours(exc: OSError, path: Path) -> bool:
    """Whether `exc` is a failure of writing `path`: a folder and what is in it, or a file and the files named
    after it beside it (sidecars, temporary files); an unnamed error when it is of a kind only writes give."""
    if not isinstance(exc.filename, str) or not exc.filename:
        return exc.errno in _UNNAMED_WRITE_ERRNOS
    if exc.errno in WRITE_ONLY_ERRNOS:
        return True
    failed, target = Path(exc.filename).absolute(), path.absolute()
    if failed == target or target in failed.parents:
        return True
    return failed.parent == target.parent and failed.name.startswith(f"{target.stem}.")


@contextlib.contextmanager
def writing(path: Path, what: str, flag: str | None = None, again: str = "run it again") -> Iterator[None]:
    """Around a command's writes of `path` (a file or a folder): `what` it is ("the report"), the `flag` that
    chose the path (the way out: another path), else what to do `again` once the disk is put right."""
    try:
        yield
    except OSError as exc:
        if not _is_ours(exc, path):
            raise
        raise InputError(write_failure(exc, path, what, flag, again)) from None


class _NamedStream:
    """A text stream whose write errors carry `name` as their file name (standard output has none)."""

    def __init__(self, stream: TextIO, name: str) -> None:
        self._stream = stream
        self._name = name

    def _named(self, exc: OSError) -> OSError:
        return OSError(exc.errno, exc.strerror, self._name) if exc.errno is not None else exc

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except OSError as exc:
            raise self._named(exc) from None

    def flush(self) -> None:
        try:
            self._stream.flush()
        except OSError as exc:
            raise self._named(exc) from None

    def __getattr__(self, attr: str):
        return getattr(self._stream, attr)


@contextlib.contextmanager
def named_stdout() -> Iterator[None]:
    """sys.stdout, while the block runs, names itself in its write errors (STDOUT)."""
    stream = sys.stdout
    sys.stdout = _NamedStream(stream, STDOUT)  # type: ignore[assignment]
    try:
        yield
    finally:
        sys.stdout = stream


def output_failure(exc: OSError) -> str | None:
    """The line for a write error that reached the top: standard output's, or one only a write gives; None for
    any other OSError (it is not known to be a write)."""
    if exc.filename == STDOUT:
        return f"{STDOUT}: could not write the output ({exc.strerror or exc}); free space where it goes, or send it " \
               "to a file on another disk"
    if exc.errno in WRITE_ONLY_ERRNOS:
        return write_failure(exc, exc.filename or "labrun", "an output")
    return None
