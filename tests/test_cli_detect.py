"""`labrun detect` and `labrun render` as an operator runs them: JSON out, one-line errors, exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from suregrip.devices.depth_files import save_depth
from suregrip.geometry import Intrinsics
from tests.conftest import labrun

INTR = "384.2,384.2,319.5,236.4"


@pytest.fixture(scope="module")
def fig7_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("scene") / "fig7.npy"
    r = labrun("render", "fig7", str(out), "--seed", "3")
    assert r.returncode == 0, r.stderr
    return out


def test_detect_prints_the_contract_json(fig7_file):
    r = labrun("detect", str(fig7_file))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["wall_depth_mm"] == pytest.approx(450.0, abs=1.0)
    assert len(out["handholds"]) == 4
    for h in out["handholds"]:
        assert {"id", "centroid_px", "centroid_camera_mm", "centroid_world_mm", "area_px", "GR", "f_u",
                "suitable", "fingers"} <= set(h)
        assert len(h["centroid_world_mm"]) == 3
        assert [f["finger"] for f in h["fingers"]] == list(range(1, 11))
        for f in h["fingers"]:
            assert {"finger", "upper", "contact", "u_mm", "v_mm", "slope_deg", "observed", "qualifies"} <= set(f)
        assert h["GR"] == pytest.approx(sum(f["qualifies"] for f in h["fingers"]) / 10)
        assert h["f_u"] == sum(f["qualifies"] and f["upper"] for f in h["fingers"])
    truth = json.loads(fig7_file.with_name("fig7.npy.json").read_text())["truth"]
    axes = np.array([t["axis_world_mm"] for t in truth["holds"]])
    found = np.array([h["centroid_world_mm"][:2] for h in out["handholds"]])
    assert np.linalg.norm(found[:, None] - axes[None], axis=2).min(axis=1).max() < 6.0


def test_png_and_flags_give_the_same_answer(tmp_path, fig7_file):
    depth = np.load(fig7_file)
    png = tmp_path / "f.png"
    import cv2

    cv2.imwrite(str(png), depth)
    r_png = labrun("detect", str(png), "--intrinsics", INTR, "--depth-units", "0.001")
    r_npy = labrun("detect", str(fig7_file))
    assert r_png.returncode == 0, r_png.stderr
    a, b = json.loads(r_png.stdout), json.loads(r_npy.stdout)
    assert [h["centroid_camera_mm"] for h in a["handholds"]] == [h["centroid_camera_mm"] for h in b["handholds"]]
    assert a["handholds"][0]["centroid_world_mm"] is None        # no pose given: no world frame


def test_table_output_is_readable(fig7_file):
    r = labrun("detect", str(fig7_file), "--table")
    assert r.returncode == 0, r.stderr
    assert "suitable" in r.stdout and "4 handhold(s)" in r.stdout


def test_empty_wall_is_no_error(tmp_path):
    p = save_depth(tmp_path / "wall.npy", np.full((480, 640), 450, np.uint16), Intrinsics.d435i_640x480())
    r = labrun("detect", str(p))
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["handholds"] == []


def _write(tmp_path, name, arr, sidecar=True):
    p = tmp_path / name
    np.save(p, arr)
    if sidecar:
        (tmp_path / (name + ".json")).write_text(json.dumps(Intrinsics.d435i_640x480().to_dict()))
    return p


BAD = {
    "missing file": (lambda t: t / "nope.npy", [], "file not found"),
    "a folder": (lambda t: t, [], "is a folder"),
    "garbage npy": (lambda t: _bytes(t / "g.npy", b"not numpy"), ["--intrinsics", INTR], "not a readable .npy"),
    "unknown suffix": (lambda t: _bytes(t / "d.tiff", b"x"), [], "point clouds (.pcd, .ply)"),
    "8-bit png": (lambda t: _png8(t), ["--intrinsics", INTR], "16-bit"),
    "float64 of strings": (lambda t: _write(t, "s.npy", np.array([["a"]])), [], "dtype"),
    "4-D array": (lambda t: _write(t, "4d.npy", np.zeros((1, 1, 480, 640), np.uint16)), [], "2-D"),
    "all zero": (lambda t: _write(t, "z.npy", np.zeros((480, 640), np.uint16)), [], "z.npy: no pixel has a depth"),
    "all NaN": (lambda t: _write(t, "n.npy", np.full((480, 640), np.nan, np.float32)), [],
                "n.npy: no pixel has a depth"),
    "colour image, channels last": (lambda t: _write(t, "rgb.npy", np.full((480, 640, 3), 450, np.uint16)), [],
                                    "rgb.npy: an array of shape (480, 640, 3) is a colour image"),
    "float ones": (lambda t: _write(t, "f1.npy", np.ones((480, 640), np.float32)), [], "looks like metres"),
    "uint16 ones": (lambda t: _write(t, "u1.npy", np.ones((480, 640), np.uint16)), [], "below 20 mm"),
    "negative int": (lambda t: _write(t, "neg.npy", np.full((480, 640), -5, np.int32)), [], "outside 0..65535"),
    "wrong size": (lambda t: _write(t, "w.npy", np.full((240, 320), 450, np.uint16)), [], "intrinsics say"),
    "no intrinsics": (lambda t: _write(t, "ni.npy", np.full((480, 640), 450, np.uint16), False), [],
                      "no intrinsics"),
    "intrinsics not numbers": (lambda t: _write(t, "x.npy", np.full((480, 640), 450, np.uint16), False),
                               ["--intrinsics", "a,b,c,d"], "four numbers"),
    "three intrinsics": (lambda t: _write(t, "x3.npy", np.full((480, 640), 450, np.uint16), False),
                         ["--intrinsics", "384,384,320"], "four numbers"),
    "zero focal length": (lambda t: _write(t, "f0.npy", np.full((480, 640), 450, np.uint16), False),
                          ["--intrinsics", "0,0,320,240"], "focal lengths must be positive"),
    "principal point outside": (lambda t: _write(t, "pp.npy", np.full((480, 640), 450, np.uint16), False),
                                ["--intrinsics", "384,384,9000,240"], "principal point"),
    "silly depth units": (lambda t: _write(t, "du.npy", np.full((480, 640), 450, np.uint16)),
                          ["--depth-units", "-1"], "depth_units"),
    "frame out of range": (lambda t: _write(t, "st.npy", np.full((2, 480, 640), 450, np.uint16)),
                           ["--frame", "5"], "out of range"),
    "frame of a png": (lambda t: _png16(t), ["--intrinsics", INTR, "--frame", "1"],
                       "p16.png: --frame 1 given, but a PNG holds a single frame"),
    "bad sidecar json": (lambda t: _badside(t), [], "not valid JSON"),
    "bad gripper": (lambda t: _write(t, "gr.npy", np.full((480, 640), 450, np.uint16)),
                    ["--gripper", "/nonexistent/g.yaml"], "gripper file not found"),
    "bad wall option": (lambda t: _write(t, "wo.npy", np.full((480, 640), 450, np.uint16)),
                        ["--wall", "median"], "--wall 'median': choose one of auto, pose, mode, local, plane"),
    "margin not a number": (lambda t: _write(t, "mn.npy", np.full((480, 640), 450, np.uint16)),
                            ["--margin-mm", "nan"], "--margin-mm nan: give a margin of 0 mm or more"),
    "negative margin": (lambda t: _write(t, "mneg.npy", np.full((480, 640), 450, np.uint16)),
                        ["--margin-mm", "-1"], "--margin-mm -1: give a margin of 0 mm or more"),
    "bad pose": (lambda t: _pose_case(t), ["--pose", "{tmp}/pose.json"], "rotation"),
}


def _bytes(p, data):
    p.write_bytes(data)
    return p


def _png8(t):
    import cv2

    p = t / "d8.png"
    cv2.imwrite(str(p), np.full((480, 640), 200, np.uint8))
    return p


def _png16(t):
    import cv2

    p = t / "p16.png"
    cv2.imwrite(str(p), np.full((480, 640), 450, np.uint16))
    return p


def _badside(t):
    p = _write(t, "bs.npy", np.full((480, 640), 450, np.uint16), False)
    (t / "bs.npy.json").write_text("{fx: 1")
    return p


def _pose_case(t):
    not_a_rotation = [[2, 0, 0], [0, 1, 0], [0, 0, 1]]
    (t / "pose.json").write_text(json.dumps({"position_mm": [0, 0, 450], "rotation": not_a_rotation}))
    return _write(t, "po.npy", np.full((480, 640), 450, np.uint16))


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_is_one_line_and_exit_2(tmp_path, case):
    make, extra, fragment = BAD[case]
    path = make(tmp_path)
    r = labrun("detect", str(path), *[a.replace("{tmp}", str(tmp_path)) for a in extra])
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert fragment in lines[0]
    assert r.stdout == ""


def test_a_float_frame_in_metres_is_refused_not_an_empty_wall(tmp_path, fig7_file):
    """Float frames hold mm (sidecar depth_units 0.001): the fig7 frame saved as float32 metres would be a wall
    at 0 mm with no handhold; it is refused with what to do, and the same frame in float mm detects as uint16."""
    side = fig7_file.with_name("fig7.npy.json").read_text()
    depth = np.load(fig7_file)
    for name, arr in (("metres.npy", depth.astype(np.float32) / 1000), ("mm.npy", depth.astype(np.float32))):
        np.save(tmp_path / name, arr)
        (tmp_path / (name + ".json")).write_text(side)
    r = labrun("detect", str(tmp_path / "metres.npy"))
    assert r.returncode == 2 and r.stdout == "" and "Traceback" not in r.stderr
    (line,) = r.stderr.strip().splitlines()
    assert str(tmp_path / "metres.npy") in line and "metres" in line and "x 1000" in line
    r_mm, r_u16 = labrun("detect", str(tmp_path / "mm.npy")), labrun("detect", str(fig7_file))
    assert r_mm.returncode == 0, r_mm.stderr
    assert json.loads(r_mm.stdout)["handholds"] == json.loads(r_u16.stdout)["handholds"]


@pytest.mark.parametrize("wall", ["auto", "mode", "local", "plane"])
def test_no_frame_gives_a_wall_at_0_mm(wall):
    """Most pixels measured a few tenths of a mm (and a strip a real 450 mm): the wall would be the 0 mm bin."""
    from suregrip.errors import InputError
    from suregrip.gripper.evaluate import detect
    from suregrip.perception.params import DetectParams

    z = np.full((480, 640), 0.3, np.float32)
    z[:20] = 450.0
    with pytest.raises(InputError, match="nearer than a depth camera measures"):
        detect(z, Intrinsics.d435i_640x480(), params=DetectParams(wall=wall))


def test_usage_errors_are_one_line_too():
    for args in (["detect"], ["detect", "x.npy", "--frame", "one"], ["no-such-command"]):
        r = labrun(*args)
        assert r.returncode == 2
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_labrun_alone_prints_the_help_not_an_empty_error():
    for args, shows in (((), "Commands"), (("rig",), "check")):
        r = labrun(*args)
        assert r.returncode == 2 and "Usage: labrun" in r.stdout and shows in r.stdout
        assert "error" not in r.stderr and "Traceback" not in r.stderr


def test_render_refuses_a_negative_seed(tmp_path):
    r = labrun("render", "fig7", str(tmp_path / "s.npy"), "--seed", "-1")
    assert r.returncode == 2 and "Traceback" not in r.stderr and not (tmp_path / "s.npy").exists()
    assert r.stderr.strip().splitlines() == ["labrun: error: --seed -1: give a whole number 0 or more (the sensor "
                                             "noise's seed)"]


@pytest.mark.parametrize(("args", "fragment"), [
    (["--distance-mm", "200"], "nearer than a D435i measures (280 mm): give --distance-mm 280 or more, or --clean"),
    (["--tilt-deg", "75", "--yaw-deg", "75"], "with the D435i's errors no pixel keeps a depth"),
])
def test_render_refuses_a_frame_with_no_depth(tmp_path, args, fragment):
    """These wrote an all-zero frame, exit 0, which labrun detect then refused."""
    out = tmp_path / "empty.npy"
    r = labrun("render", "fig7", str(out), *args)
    assert r.returncode == 2 and "Traceback" not in r.stderr and not out.exists()
    assert len(r.stderr.strip().splitlines()) == 1 and "fig7: no pixel of the rendered frame has a depth" in r.stderr
    assert fragment in r.stderr
    assert labrun("render", "fig7", str(out), "--distance-mm", "200", "--clean").returncode == 0


def test_render_rejects_unknown_scene(tmp_path):
    r = labrun("render", "moon", str(tmp_path / "m.npy"))
    assert r.returncode == 2 and "not built in" in r.stderr


@pytest.mark.parametrize(("flag", "value"), [("--theta-min-deg", "200"), ("--theta-min-deg", "0"),
                                             ("--theta-min-deg", "nan"), ("--gr-min", "1.5"), ("--gr-min", "-0.1"),
                                             ("--fu-min", "-3"), ("--fu-min", "6")])
def test_out_of_range_thresholds_are_one_line_naming_the_flag(fig7_file, flag, value):
    r = labrun("detect", str(fig7_file), flag, value)
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and flag in lines[0] and "Traceback" not in r.stderr, r.stderr
    if flag == "--fu-min" and value == "6":
        assert "5 upper fingers" in lines[0]          # the PSG-10 has five upper fingers


def test_thresholds_are_checked_where_they_are_made():
    from suregrip.errors import InputError
    from suregrip.gripper.metrics import Thresholds

    for bad in ({"theta_s_min_deg": 200.0}, {"GR_min": 1.5}, {"f_u_min": -3}, {"f_u_min": 2.5}):
        with pytest.raises(InputError, match=next(iter(bad))):
            Thresholds(**bad)
    assert Thresholds(90.0, 1.0, 0).theta_s_min_deg == 90.0      # the bounds themselves are allowed


@pytest.fixture(scope="module")
def oblique_map(tmp_path_factory):
    d = tmp_path_factory.mktemp("oblique")
    assert labrun("render", "fig7", str(d / "v.npy"), "--tilt-deg", "35").returncode == 0
    r = labrun("map", str(d / "v.npy"), "--out", str(d / "m.npy"))
    assert r.returncode == 0, r.stderr
    return d


def _title_and_header(stdout: str) -> tuple[str, str]:
    lines = stdout.splitlines()
    head = next(i for i, x in enumerate(lines) if "┃ id" in x)
    return " ".join(" ".join(lines[:head - 1]).split()), lines[head]      # the title wraps at words


def test_the_table_of_a_map_gives_its_grid_not_the_virtual_camera_distance(oblique_map):
    m = oblique_map / "m.npy"
    j = labrun("detect", str(m))
    assert j.returncode == 0, j.stderr
    grid = json.loads(j.stdout)["wall_map"]               # contracts §4.2: detection ran on a wall map
    side = json.loads((oblique_map / "m.npy.json").read_text())["summary"]
    assert (grid["rows"], grid["cols"], grid["cell_mm"]) == (side["rows"], side["cols"], side["cell_mm"])
    r = labrun("detect", str(m), "--table")
    assert r.returncode == 0, r.stderr
    title, header = _title_and_header(r.stdout)
    assert "wall at" not in title and "100000" not in title
    assert "SIMULATED map" in title and "SIMULATED frame" not in title      # made from rendered frames
    assert f"wall map of {side['cols']} x {side['rows']} cells of {side['cell_mm']:g} mm" in title
    assert "area cells" in header and "area px" not in header
    # the posed frame itself: its camera's wall distance is real, its areas are map cells too
    v = labrun("detect", str(oblique_map / "v.npy"), "--table")
    title, header = _title_and_header(v.stdout)
    assert "wall at 450 mm" in title and "wall map of" in title and "area cells" in header


def test_table_slopes_read_by_themselves(oblique_map):
    """'-' is a finger without contact, '?' a contact the camera did not see; no cell is '-?' (both at once)."""
    j = json.loads(labrun("detect", str(oblique_map / "m.npy")).stdout)
    r = labrun("detect", str(oblique_map / "m.npy"), "--table")
    rows = [x for x in r.stdout.splitlines() if x.startswith("│")]
    assert len(rows) == len(j["handholds"]) > 0
    unseen = 0
    for h, row in zip(j["handholds"], rows, strict=True):
        cells = row.split("│")[-2].split()
        assert len(cells) == len(h["fingers"])
        for f, c in zip(h["fingers"], cells, strict=True):
            if not f["contact"]:
                assert c == "-"
            elif f["slope_deg"] is None:
                assert c == "?"
                unseen += 1
            else:
                assert c == str(round(f["slope_deg"]))
    assert unseen                                   # this view hides some contacts
    legend = r.stdout[r.stdout.index("└"):]
    assert "'-' no contact" in legend and "'?' a contact the camera did not observe" in legend


@pytest.mark.parametrize(("rotation", "position", "fragment"), [
    ([[1, 0, 0], [0, 1, 0], [0, 0, 1]], [310, 402.5, 450], "looks 180° off the wall's normal"),
    ([[1, 0, 0], [0, 0, -1], [0, 1, 0]], [310, 402.5, 450], "looks 90° off the wall's normal"),
    ([[1, 0, 0], [0, -1, 0], [0, 0, -1]], [310, 402.5, -450], "z = -450 puts the camera behind the wall"),
])
def test_a_pose_that_does_not_face_the_wall_is_refused(tmp_path, fig7_file, rotation, position, fragment):
    """A camera-to-world pose looking away from (or along) the wall gave exit 0 with "wall_depth_mm": NaN (not
    JSON) and no handhold; one behind the wall put every hold 850 mm behind it. Both are one line, exit 2."""
    pose = tmp_path / "pose.json"
    pose.write_text(json.dumps({"position_mm": position, "rotation": rotation}))
    r = labrun("detect", str(fig7_file), "--pose", str(pose))
    assert r.returncode == 2 and r.stdout == "" and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and f"{pose}: camera pose: " in r.stderr and fragment in r.stderr


@pytest.mark.parametrize("flag", ["yes", "true", 1])
def test_a_simulated_mark_that_is_not_true_or_false_is_refused(tmp_path, flag):
    """A sidecar saying "simulated": "yes" (or 1) was read as a camera's frame: "simulated": false."""
    p = _write(tmp_path, "s.npy", np.full((480, 640), 450, np.uint16))
    side = tmp_path / "s.npy.json"
    side.write_text(json.dumps(json.loads(side.read_text()) | {"simulated": flag}))
    r = labrun("detect", str(p))
    assert r.returncode == 2 and r.stdout == "" and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [f"labrun: error: {side}: simulated must be true or false (JSON), "
                                             f"got {flag!r}"]
