"""The band test's pixel rectangles: cutting each section's search to its rectangle loses no point.

The sections only look at the pixels of a rectangle per (hold, plane) that bounds the band and the
reach at the window's depths (sections._band_rects). Against the whole window, the points within
reach must be the same ones, in the same order, on flat boards and on natural terrain.
"""

from __future__ import annotations

import numpy as np
import pytest

from suregrip.gripper.evaluate import _section_args
from suregrip.perception import sections
from suregrip.perception.handholds import DetectParams, analyse_frame
from suregrip.sim.noise import D435iNoise
from tests.conftest import climblab, cone, fig7


def _within_reach(geom, rects, cos, sin, band_mm, reach_mm):
    cands = geom.candidates
    centres = np.array([c.centroid_ab_mm for c in cands], np.float32)
    flat, counts = sections._band_hits(geom.rays.a_mm, geom.rays.b_mm, rects, centres, cos, sin, band_mm / 2)
    row = np.repeat(np.arange(len(counts)), counts)
    hold = row // len(cos)
    x = geom.rays.a_mm.reshape(-1)[flat] - centres[hold, 0]
    y = geom.rays.b_mm.reshape(-1)[flat] - centres[hold, 1]
    near = x * x + y * y <= reach_mm * reach_mm
    return row[near], flat[near]


@pytest.mark.parametrize("scene", ["fig7", "cone70", "testfield", "testfield_far"])
@pytest.mark.parametrize("seed", [0, 3])
def test_rectangles_keep_every_band_point(gripper, scene, seed):
    rs = {"fig7": fig7, "cone70": lambda: cone(70.0), "testfield": lambda: climblab("testfield"),
          "testfield_far": lambda: climblab("testfield", 800.0)}[scene]()
    params = DetectParams()
    geom = analyse_frame(rs.frame(D435iNoise(), seed), rs.intr, params, gripper.reach_mm, rs.pose)
    assert geom.candidates
    args = _section_args(geom, gripper, params)
    cos, sin = sections._unit_cached(tuple(np.asarray(args["plane_angles_deg"], float).tolist()))
    n_half = int(np.ceil(args["half_length_mm"] / args["bin_mm"]))
    reach = n_half * args["bin_mm"] + args["bin_mm"] / 2
    windows = np.array([c.window for c in geom.candidates], np.int64)
    centres = np.array([c.centroid_ab_mm for c in geom.candidates], np.float32)
    cut = sections._band_rects(geom.rays, windows, centres, cos, sin, args["band_mm"] / 2, reach)
    whole = np.repeat(windows[:, None, :], len(cos), axis=1)
    # the rectangles are real cuts (else this test proves nothing) and stay inside the windows
    def area(r):
        return np.maximum(r[..., 2] - r[..., 0], 0) * np.maximum(r[..., 3] - r[..., 1], 0)

    assert area(cut).sum() < 0.8 * area(whole).sum()
    assert (cut[..., :2] >= whole[..., :2]).all() and (cut[..., 2:] <= whole[..., 2:]).all()
    row_cut, flat_cut = _within_reach(geom, cut, cos, sin, args["band_mm"], reach)
    row_all, flat_all = _within_reach(geom, whole, cos, sin, args["band_mm"], reach)
    assert len(flat_all) > 100 * len(geom.candidates)
    np.testing.assert_array_equal(row_cut, row_all)
    np.testing.assert_array_equal(flat_cut, flat_all)
