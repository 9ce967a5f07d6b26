"""Every output path of labrun, run into a file where a folder must be (or a folder where a file must be):
one line on stderr naming the path and what to do, exit 2, no traceback, nothing written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from suregrip.devices.depth_files import save_depth
from suregrip.geometry import Intrinsics
from tests.conftest import REPO, labrun

PAPER = str(REPO / "results" / "paper")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, str]:
    """A flat depth frame with its sidecar and a one-trial grip-state index: inputs the commands accept."""
    from tests.test_import_trials import csv_trial

    d = tmp_path_factory.mktemp("inputs")
    frame = save_depth(d / "wall.npy", np.full((480, 640), 450, np.uint16), Intrinsics.d435i_640x480())
    csv_trial(d / "t1.csv", True, 1)
    (d / "index.csv").write_text("file,case\nt1.csv,grasp_success\n")
    return {"frame": str(frame), "index": str(d / "index.csv")}


#: case -> (labrun arguments with {T} the temp folder, {afile} a plain file in it; the path the line must name;
#: what the line says)
CASES = {
    "report --out a file": (["report", PAPER, "--out", "{afile}"], "{afile}", "is a file, not a folder"),
    "report --out inside a file": (["report", PAPER, "--out", "{afile}/rep"], "{afile}/rep", "is a file"),
    "detect --debug-dir a file": (["detect", "{frame}", "--debug-dir", "{afile}"], "{afile}", "is a file"),
    "detect --debug-dir inside a file": (["detect", "{frame}", "--debug-dir", "{afile}/sub"], "{afile}/sub",
                                         "is a file"),
    "detect --overlay a folder": (["detect", "{frame}", "--overlay", "{T}"], "{T}", "is a folder"),
    "detect --overlay inside a file": (["detect", "{frame}", "--overlay", "{afile}/o.png"], "{afile}/o.png",
                                       "{afile} is a file, not a folder"),
    "detect --overlay not an image": (["detect", "{frame}", "--overlay", "{T}/o.txt"], "{T}/o.txt",
                                      "image suffix"),
    "detect --overlay in a missing folder": (["detect", "{frame}", "--overlay", "{T}/none/o.png"], "{T}/none/o.png",
                                             "does not exist"),
    "render OUT inside a file": (["render", "fig7", "{afile}/x.npy"], "{afile}/x.npy", "is a file"),
    "render OUT a folder": (["render", "fig7", "{T}"], "{T}", "is a folder"),
    "map --out inside a file": (["map", "{frame}", "--out", "{afile}/m.npy"], "{afile}/m.npy", "is a file"),
    "import --out a file": (["import", "protocols/grip_state.yaml", "{index}", "--out", "{afile}"], "{afile}",
                            "is a file"),
    "record OUT inside a file": (["record", "rigs/sim.yaml", "{afile}/x.bag", "--frames", "1", "--scene", "fig7"],
                                 "{afile}/x.bag", "{afile} is a file, not a folder"),
    "run --out a file": (["run", "protocols/pull_cone.yaml", "--yes", "--out", "{afile}"], "{afile}", "is a file"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_an_output_path_in_the_way_is_one_line_and_exit_2(tmp_path, inputs, case):
    args, named, says = CASES[case]
    afile = tmp_path / "afile"
    afile.write_text("not a folder\n")
    subst = dict(inputs, T=str(tmp_path), afile=str(afile))
    before = sorted(p.name for p in tmp_path.iterdir())
    r = labrun(*[a.format(**subst) for a in args])
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("labrun: error: ")
    assert named.format(**subst) in lines[0] and says.format(**subst) in lines[0], lines[0]
    assert afile.read_text() == "not a folder\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_good_output_paths_are_written(tmp_path, inputs):
    r = labrun("detect", inputs["frame"], "--overlay", str(tmp_path / "o.jpg"), "--debug-dir",
               str(tmp_path / "new" / "stages"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "o.jpg").stat().st_size > 0
    assert (tmp_path / "new" / "stages" / "0_input.png").exists()
    r = labrun("render", "fig7", str(tmp_path / "made" / "f.npy"), "--clean")
    assert r.returncode == 0, r.stderr
    assert Path(tmp_path / "made" / "f.npy.json").exists()


def test_the_report_picture_writers_refuse_the_paths_the_cli_refuses(tmp_path):
    """write_png / write_stages check with suregrip.output_paths, the CLI's own checks: the same lines."""
    from suregrip.errors import InputError
    from suregrip.report.overlay import write_png, write_stages

    picture = np.zeros((4, 4, 3), np.uint8)
    afile = tmp_path / "afile"
    afile.write_text("not a folder\n")
    for bad, says in ((tmp_path / "none" / "o.png", "folder .*none does not exist; create it or give --overlay"),
                      (tmp_path / "o.txt", "--overlay is an image; end its name in an image suffix"),
                      (tmp_path, "is a folder; give --overlay the name of a picture")):
        with pytest.raises(InputError, match=says):
            write_png(bad, picture)
    with pytest.raises(InputError, match="is a file, not a folder; give --debug-dir a folder"):
        write_stages(None, afile)
    assert write_png(tmp_path / "o.png", picture).stat().st_size > 0
