"""Hand-eye terrain map (docs/contracts.md §4.7): views fused into a world relief grid, handholds detected on it.

A steep cone seen off-axis hides its far flank, so those contacts are unobserved guesses; three views
from the left, the right and below, fused into one map, see every flank.
"""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

from suregrip.cli import main
from suregrip.devices.depth_files import load_depth, save_depth
from suregrip.devices.terrain_files import load_map, save_map
from suregrip.geometry import CameraPose, Intrinsics, deproject, look_at
from suregrip.gripper.evaluate import detect
from suregrip.perception.gap_fill import fill_gaps
from suregrip.perception.terrain_map import DepthView, fuse_views
from suregrip.sim.noise import D435iNoise
from suregrip.sim.scene import Scene, TruncatedCone
from suregrip.sim.scenes import render_scene
from suregrip.sim.truth import cone_contacts
from tests.conftest import labrun

CONE75 = TruncatedCone(0.0, 0.0, 110.0, 50.0, 75.0)
SCENE = Scene((CONE75,), name="cone75")
VIEW_EYES = {"left": (-200.0, 0.0, 420.0), "right": (200.0, 0.0, 420.0), "below": (0.0, -200.0, 420.0)}


@functools.cache
def off_axis():
    return render_scene(SCENE, CameraPose.square_to_wall(-190.0, 0.0, 450.0))


@functools.cache
def view(name: str):
    return render_scene(SCENE, look_at(VIEW_EYES[name], (0.0, 0.0, 0.0)))


def three_views(noise: D435iNoise | None = None) -> list[DepthView]:
    return [DepthView(view(n).frame(noise, seed), view(n).intr, view(n).pose) for seed, n in enumerate(VIEW_EYES)]


@functools.cache
def fused(noisy: bool = False):
    return fuse_views(three_views(D435iNoise() if noisy else None))


def _detect_map(tmap, gripper):
    depth, intr, pose = tmap.as_depth_frame()
    det = detect(depth, intr, gripper, pose=pose)
    assert len(det.handholds) == 1
    return det.handholds[0]


def test_single_off_axis_view_guesses_the_hidden_flank(gripper):
    rs = off_axis()
    h = detect(rs.frame(), rs.intr, gripper, pose=rs.pose).handholds[0]
    # the camera sits at x = -190: fingers 1, 2, 9, 10 (18°, 54°, 306°, 342°) reach the far flank
    assert [k + 1 for k in np.flatnonzero(~h.fit.observed)] == [1, 2, 9, 10]
    assert not h.metrics.qualifies[~h.fit.observed].any()


@pytest.mark.parametrize("noisy", [False, True], ids=["clean", "d435i-noise"])
def test_three_fused_views_observe_every_finger(gripper, noisy):
    tmap = fused(noisy)
    h = _detect_map(tmap, gripper)
    truth = cone_contacts(CONE75, gripper)
    assert h.fit.contact.all() and h.fit.observed.all()
    slope_err = np.abs(h.fit.slope_deg - np.array([c.slope_deg for c in truth]))
    assert slope_err.max() <= 2.0, slope_err            # clean: <= 1.1°, noisy: <= 1.3° (seeds 0-2)
    np.testing.assert_allclose(np.abs(h.fit.u_mm), [abs(c.u_mm) for c in truth], atol=1.0)
    np.testing.assert_allclose(h.fit.v_mm, [c.v_mm for c in truth], atol=1.0)
    assert np.linalg.norm(h.centroid_world_mm[:2]) < 1.0
    assert abs(h.centroid_world_mm[2] - 50.0) < 1.0
    assert h.metrics.qualifies.all() and h.metrics.suitable


def test_virtual_camera_is_orthographic_to_a_tenth_of_a_millimetre():
    tmap = fused()
    depth, intr, pose = tmap.as_depth_frame()
    assert depth.dtype == np.float32 and depth.shape == tmap.shape
    assert np.array_equal(np.isnan(depth), np.isnan(tmap.relief_mm))
    v, u = np.mgrid[0 : intr.height, 0 : intr.width]
    world = pose.to_world(deproject(u, v, depth.astype(np.float64), intr))
    lateral = np.hypot(world[..., 0] - tmap.x_mm[None, :], world[..., 1] - tmap.y_mm[:, None])
    assert np.nanmax(lateral) <= tmap.orthographic_error_mm() + 1e-3
    assert np.nanmax(lateral) < 0.1                 # 0.04 mm: the cone stands near the map centre
    assert tmap.orthographic_error_mm() < 0.5        # bound: half-diagonal * max relief / 1e5 mm
    assert np.nanmax(np.abs(world[..., 2] - tmap.relief_mm)) < 0.01    # float32 depth at 1e5 mm


def _flat_frame(intr: Intrinsics, distance_mm: float = 400.0) -> np.ndarray:
    return np.full((intr.height, intr.width), int(distance_mm), np.uint16)


SMALL = Intrinsics(160, 120, 200.0, 200.0, 79.5, 59.5)


def test_map_contract_rows_columns_origin_nan_and_views():
    frame = _flat_frame(SMALL)
    frame[:30, :40] = 380                       # image top left: a block 20 mm proud
    pose = CameraPose.square_to_wall(101.0, 51.0, 400.0)     # pixel centres on cell centres: no rounding ties
    tmap = fuse_views([(frame, SMALL, pose)], cell_mm=2.0, bounds_mm=(-300.0, 500.0, -200.0, 300.0))
    assert tmap.relief_mm.dtype == np.float32 and tmap.views.dtype == np.uint16
    assert tmap.cell_mm == 2.0 and tmap.origin_mm == (-300.0, 300.0)     # centre of cell [0, 0]: top left
    assert tmap.shape == (251, 401)
    np.testing.assert_allclose(tmap.x_mm[[0, -1]], [-300.0, 500.0])
    np.testing.assert_allclose(tmap.y_mm[[0, -1]], [300.0, -200.0])      # row 0 is the top (largest y)
    # the camera sees x 101 ± 160, y 51 ± 120 of the wall (pixel pitch 2 mm)
    r, c = tmap.cell_of([100.0, 0.0, 180.0, -250.0], [50.0, 150.0, -40.0, 250.0])
    centre, block, low_right, outside = zip(r, c, strict=True)
    assert tmap.relief_mm[centre] == pytest.approx(0.0, abs=0.01) and tmap.views[centre] == 1
    assert tmap.relief_mm[block] == pytest.approx(20.0, abs=0.05)        # world top left = image top left
    assert tmap.relief_mm[low_right] == pytest.approx(0.0, abs=0.01)
    assert np.isnan(tmap.relief_mm[outside]) and tmap.views[outside] == 0 and np.isnan(tmap.spread_mm[outside])
    seen = tmap.views > 0
    assert np.array_equal(seen, np.isfinite(tmap.relief_mm))             # pitch = cell: nothing gap-filled
    ys, xs = np.nonzero(seen)
    assert tmap.x_mm[xs].min() == pytest.approx(-60.0, abs=2) and tmap.x_mm[xs].max() == pytest.approx(260, abs=2)
    assert tmap.y_mm[ys].max() == pytest.approx(170.0, abs=2) and tmap.y_mm[ys].min() == pytest.approx(-70, abs=2)


def test_views_count_frames_and_cells_keep_the_top_of_their_samples():
    frame = _flat_frame(SMALL)
    a = CameraPose.square_to_wall(1.0, 1.0, 400.0)
    b = CameraPose.square_to_wall(61.0, 1.0, 400.0)
    raised = CameraPose.square_to_wall(1.0, 1.0, 430.0)   # the same wall seen 30 mm higher: an overhang
    wide = Intrinsics(320, 240, 400.0, 400.0, 159.5, 119.5)   # different intrinsics are fine
    tmap = fuse_views([(frame, SMALL, a), (frame, SMALL, b), (_flat_frame(wide), wide, a)], cell_mm=2.0)
    r, c = tmap.cell_of([-130.0, 30.0, 200.0], [0.0, 0.0, 0.0])
    assert list(tmap.views[r, c]) == [2, 3, 1]
    assert np.nanmax(np.abs(tmap.relief_mm)) < 0.01
    # samples within band_mm of each other: the median; farther apart: the top cluster's median
    t2 = fuse_views([(frame, SMALL, a), (frame - 1, SMALL, a), (frame - 5, SMALL, a)], cell_mm=2.0)
    assert t2.relief_mm[t2.cell_of(0.0, 0.0)] == pytest.approx(1.0, abs=0.02)
    assert t2.spread_mm[t2.cell_of(0.0, 0.0)] == pytest.approx(5.0, abs=0.02)
    t3 = fuse_views([(frame, SMALL, a), (frame, SMALL, a), (frame, SMALL, raised)], cell_mm=2.0)
    assert t3.relief_mm[t3.cell_of(0.0, 0.0)] == pytest.approx(30.0, abs=0.02)
    assert t3.spread_mm[t3.cell_of(0.0, 0.0)] == pytest.approx(30.0, abs=0.02)


def test_small_gaps_are_filled_but_occlusion_edges_are_not():
    z = np.full((5, 9), np.nan, np.float32)
    z[2, 0:2] = 0.0
    z[2, 3] = 4.0            # one-cell gap, 2 mm/cell: a flank, filled
    z[2, 6:9] = 60.0         # two-cell gap up 56 mm: an occlusion edge, not filled
    out = fill_gaps(z, 2, np.tan(np.deg2rad(80.0)))
    assert out[2, 2] == pytest.approx(2.0)
    assert np.isnan(out[2, 4:6]).all() and np.isnan(out[0]).all()
    # pixel pitch (1.17 mm at 450 mm) coarser than a 1 mm cell: gap cells are interpolated, views 0
    tmap = fused()
    filled = np.isfinite(tmap.relief_mm) & (tmap.views == 0)
    assert filled.any()
    assert fuse_views(three_views(), fill_gap_cells=0).seen.sum() < tmap.seen.sum()


def test_bad_fusion_input():
    from suregrip.errors import InputError

    with pytest.raises(InputError, match="no frames"):
        fuse_views([])
    with pytest.raises(InputError, match="cell_mm"):
        fuse_views([(_flat_frame(SMALL), SMALL, CameraPose())], cell_mm=0)
    with pytest.raises(InputError, match="no frame has a valid"):
        fuse_views([(np.zeros((120, 160), np.uint16), SMALL, CameraPose.square_to_wall(0, 0, 400))])


@pytest.fixture(scope="module")
def frames_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("handeye")
    entries = []
    for name in VIEW_EYES:
        rs = view(name)
        save_depth(folder / f"{name}.npy", rs.frame(), rs.intr)          # sidecar: intrinsics only
        entries.append({"file": f"{name}.npy", **rs.pose.to_dict()})
    (folder / "poses.json").write_text(json.dumps(entries))
    return folder


def test_labrun_map_and_detect_on_the_map(frames_dir, tmp_path, gripper):
    files = [str(frames_dir / f"{n}.npy") for n in VIEW_EYES]
    out = tmp_path / "map.npy"
    res = labrun("map", *files, "--poses", str(frames_dir / "poses.json"), "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert len(res.stdout.strip().splitlines()) == 1 and "cells seen" in res.stdout and "3 frames" in res.stdout
    side = json.loads((tmp_path / "map.npy.json").read_text())
    assert side["kind"] == "heightmap" and side["cell_mm"] == 1.0 and side["views"] == "map.views.npy"
    tmap = load_map(out)
    assert tmap.views.max() == 3 and tmap.origin_mm == tuple(side["origin_mm"])
    np.testing.assert_array_equal(np.load(tmp_path / "map.views.npy"), tmap.views)

    res = labrun("detect", str(out))
    assert res.returncode == 0, res.stderr
    holds = json.loads(res.stdout)["handholds"]
    assert len(holds) == 1
    x, y, z = holds[0]["centroid_world_mm"]
    assert np.hypot(x, y) < 1.0 and abs(z - 50.0) < 1.0
    assert all(f["observed"] and f["contact"] for f in holds[0]["fingers"])
    assert all(abs(f["slope_deg"] - 75.0) <= 2.0 for f in holds[0]["fingers"])


def test_map_from_the_poses_file_alone_and_a_saved_map_round_trips(frames_dir, tmp_path, capsys):
    out = tmp_path / "m.npy"
    assert main(["map", "--poses", str(frames_dir / "poses.json"), "--out", str(out), "--cell-mm", "2"]) == 0
    assert "cells of 2 mm from 3 frames" in capsys.readouterr().out
    tmap = load_map(out)
    assert tmap.cell_mm == 2.0
    save_map(tmp_path / "copy.npy", tmap)
    again = load_map(tmp_path / "copy.npy")
    np.testing.assert_array_equal(again.relief_mm, tmap.relief_mm)
    np.testing.assert_array_equal(again.views, tmap.views)
    image = load_depth(out)                    # load_depth recognises the heightmap sidecar
    assert image.depth.dtype == np.float32 and image.pose is not None
    assert image.intr.fx == pytest.approx(1e5 / 2.0)


def _one_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_labrun_map_bad_input(frames_dir, tmp_path, capsys):
    poses = json.loads((frames_dir / "poses.json").read_text())
    left = str(frames_dir / "left.npy")
    # a missing frame
    assert main(["map", left, str(tmp_path / "nope.npy"), "--poses", str(frames_dir / "poses.json"),
                 "--out", str(tmp_path / "m.npy")]) == 2
    assert "nope.npy: frame not found" in _one_error(capsys)
    # a pose that is not a rotation
    bad = [dict(poses[0], rotation=[[2, 0, 0], [0, 1, 0], [0, 0, 1]])] + poses[1:]
    (tmp_path / "bad_poses.json").write_text(json.dumps([dict(e, file=str(frames_dir / e["file"])) for e in bad]))
    assert main(["map", "--poses", str(tmp_path / "bad_poses.json"), "--out", str(tmp_path / "m.npy")]) == 2
    assert "entry 1" in (msg := _one_error(capsys)) and "not a proper rotation" in msg
    # a frame without intrinsics
    np.save(tmp_path / "bare.npy", np.load(left))
    assert main(["map", left, str(tmp_path / "bare.npy"), "--out", str(tmp_path / "m.npy"), "--poses",
                 str(frames_dir / "poses.json")]) == 2
    assert "no intrinsics" in _one_error(capsys)
    # a frame the poses file does not list, and no poses at all
    assert main(["map", str(tmp_path / "bare.npy"), "--out", str(tmp_path / "m.npy")]) == 2
    assert "no intrinsics" in _one_error(capsys)
    save_depth(tmp_path / "other.npy", np.load(left), view("left").intr)
    assert main(["map", str(tmp_path / "other.npy"), "--poses", str(frames_dir / "poses.json"),
                 "--out", str(tmp_path / "m.npy")]) == 2
    assert "no camera pose" in _one_error(capsys)
    # two frames that share no cell
    flat = _flat_frame(SMALL)
    far = [CameraPose.square_to_wall(0.0, 0.0, 400.0), CameraPose.square_to_wall(2000.0, 0.0, 400.0)]
    for i, pose in enumerate(far):
        save_depth(tmp_path / f"far{i}.npy", flat, SMALL, pose)
    assert main(["map", str(tmp_path / "far0.npy"), str(tmp_path / "far1.npy"),
                 "--out", str(tmp_path / "m.npy")]) == 2
    assert "do not overlap" in _one_error(capsys)
    assert not (tmp_path / "m.npy").exists()
    # a frame with no depth at all, and bounds no frame sees: said so, not "do not overlap"
    save_depth(tmp_path / "empty.npy", np.zeros_like(flat), SMALL, far[0])
    assert main(["map", str(tmp_path / "empty.npy"), str(tmp_path / "far0.npy"), "--out", str(tmp_path / "m.npy")]) == 2
    assert "empty.npy: no pixel has a depth" in _one_error(capsys)
    assert main(["map", str(tmp_path / "far0.npy"), "--bounds", "9000,9100,9000,9100",
                 "--out", str(tmp_path / "m.npy")]) == 2
    assert "--bounds '9000,9100,9000,9100': no frame sees the wall inside these bounds" in _one_error(capsys)
    # a poses file whose camera looks away from the wall
    away = [dict(poses[0], rotation=[[1, 0, 0], [0, 1, 0], [0, 0, 1]])] + poses[1:]
    (tmp_path / "away.json").write_text(json.dumps([dict(e, file=str(frames_dir / e["file"])) for e in away]))
    assert main(["map", "--poses", str(tmp_path / "away.json"), "--out", str(tmp_path / "m.npy")]) == 2
    assert "looks 180° off the wall's normal" in _one_error(capsys)
    assert not (tmp_path / "m.npy").exists()
    # flags that do not apply to a map
    assert main(["map", str(tmp_path / "far0.npy"), "--out", str(tmp_path / "one.npy"), "--cell-mm", "4"]) == 0
    capsys.readouterr()
    assert main(["detect", str(tmp_path / "one.npy"), "--intrinsics", "1,1,1,1"]) == 2
    assert "is a terrain map" in _one_error(capsys)


def test_labrun_map_bounds_crop_the_map(frames_dir, tmp_path):
    out = tmp_path / "cropped.npy"
    res = labrun("map", "--poses", str(frames_dir / "poses.json"), "--out", str(out), "--bounds", "-80,80,-60,60")
    assert res.returncode == 0, res.stderr
    tmap = load_map(out)
    xs, ys = tmap.x_mm, tmap.y_mm
    assert xs.min() >= -80.5 and xs.max() <= 80.5 and ys.min() >= -60.5 and ys.max() <= 60.5
    for bad in ("1,2,3", "5,1,0,4", "a,b,c,d"):
        res = labrun("map", "--poses", str(frames_dir / "poses.json"), "--out", str(out), "--bounds", bad)
        assert res.returncode == 2 and "--bounds" in res.stderr and res.stderr.count("\n") == 1
