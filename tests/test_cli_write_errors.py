"""A write that fails after the up-front path checks passed (a full disk: writing to /dev/full gives ENOSPC on
Linux) is one line on stderr naming the file, what happened and what to do, exit 2; no traceback, and no
"written" claimed on stdout."""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from suregrip.cli.writing import writing
from suregrip.devices.depth_files import save_depth
from suregrip.errors import InputError
from suregrip.geometry import CameraPose, Intrinsics
from tests.conftest import REPO, labrun

pytestmark = pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs Linux's /dev/full")

PAPER = REPO / "results" / "paper"
FULL = "No space left on device"


@pytest.fixture(scope="module")
def frame(tmp_path_factory) -> Path:
    """A flat depth frame with its sidecar and pose (square to the wall 450 mm away): an input detect and map
    accept."""
    return save_depth(tmp_path_factory.mktemp("in") / "wall.npy", np.full((480, 640), 450, np.uint16),
                      Intrinsics.d435i_640x480(), CameraPose(position_mm=np.array([0.0, 0.0, 450.0])))


def _full(path: Path) -> Path:
    """`path` made a link to /dev/full: every write to it fails with ENOSPC, as on a full disk."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.symlink_to("/dev/full")
    return path


def _run_folder(tmp_path: Path) -> Path:
    """A copy of a published run folder whose journal is on a full disk."""
    run = tmp_path / "run"
    shutil.copytree(PAPER / "table_i", run)
    _full(run / "journal.jsonl")
    return run


def _assert_one_line(r: subprocess.CompletedProcess, named: Path | str, remedy: str = "free space") -> str:
    assert r.returncode == 2, (r.returncode, r.stdout[-500:], r.stderr[-2000:])
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    line = lines[0]
    assert line.startswith("labrun: error: "), line
    assert f"{named}:" in line and FULL in line and remedy in line, line
    return line


#: case -> (set-up in the temp folder giving the labrun arguments, the path the line must name, the way out)
CASES = {
    "render OUT.npy": (lambda t, f: ["render", "fig7", str(_full(t / "f.npy"))], "f.npy", "give OUT"),
    "render OUT.png": (lambda t, f: ["render", "fig7", str(_full(t / "f.png"))], "f.png", "give OUT"),
    "render OUT's sidecar": (lambda t, f: ["render", "fig7", str(_full(t / "f.npy.json").with_suffix(""))],
                             "f.npy", "give OUT"),
    "detect --overlay": (lambda t, f: ["detect", str(f), "--overlay", str(_full(t / "o.png"))], "o.png",
                         "give --overlay"),
    "detect --debug-dir": (lambda t, f: ["detect", str(f), "--debug-dir", str(_full(t / "d" / "0_input.png").parent)],
                           "d", "give --debug-dir"),
    "map --out": (lambda t, f: ["map", str(f), "--out", str(_full(t / "m.npy"))], "m.npy", "give --out"),
    "report --out": (lambda t, f: ["report", str(PAPER / "table_i"), "--format", "html", "--out",
                                   str(_full(t / "rep" / "report.html").parent)], "rep", "give --out"),
    "note": (lambda t, f: ["note", str(_run_folder(t)), "gauge re-zeroed"], "run/journal.jsonl",
             "then run labrun note again"),
    "exclude": (lambda t, f: ["exclude", str(_run_folder(t)), "--reason", "loose bolt"], "run/journal.jsonl",
                "then run labrun exclude again"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_full_disk_while_writing_is_one_line_and_exit_2(tmp_path, frame, case):
    setup, named, way_out = CASES[case]
    r = labrun(*setup(tmp_path, frame))
    line = _assert_one_line(r, tmp_path / named)
    assert way_out in line, line
    assert r.stdout == ""             # nothing claims to be written


@pytest.mark.parametrize("args", [["detect", "{frame}"], ["derive", str(PAPER), "--json"],
                                  ["runs", str(PAPER), "--json"], ["schema"]])
def test_standard_output_on_a_full_disk_is_one_line_and_exit_2(frame, args):
    exe = Path(sys.executable).with_name("labrun")      # as conftest.labrun finds it (no PATH or VIRTUAL_ENV in CI)
    with open("/dev/full", "w") as full:
        r = subprocess.run([str(exe), *[a.format(frame=frame) for a in args]], stdout=full, stderr=subprocess.PIPE,
                           text=True, cwd=REPO, timeout=120)
    r.stdout = ""
    _assert_one_line(r, "standard output", "free space")


def test_an_error_of_another_file_inside_a_write_is_not_called_a_write(tmp_path):
    """A read of an input inside the block (its own file name, not the output's) goes on as the OSError it is."""
    read = OSError(errno.EACCES, "Permission denied", str(tmp_path / "inputs" / "frame.npy"))
    with pytest.raises(OSError) as caught, writing(tmp_path / "out" / "map.npy", "the terrain map", "--out"):
        raise read
    assert caught.value is read
    with pytest.raises(InputError, match=r"map\.views\.npy: could not write the terrain map \(Permission denied\); "
                                         r"make that folder writable, or give --out a path in another folder"), \
            writing(tmp_path / "out" / "map.npy", "the terrain map", "--out"):
        raise OSError(errno.EACCES, "Permission denied", str(tmp_path / "out" / "map.views.npy"))
