"""The wall map's compiled kernels against their plain numpy twins, and both against hand-made truth."""

from __future__ import annotations

import numpy as np
import pytest

from suregrip.geometry import deproject
from suregrip.perception.cell_bins import Grid, bin_cells, bin_cells_numpy, cell_top_medians, cell_top_medians_numpy
from suregrip.perception.gap_fill import fill_gaps, fill_gaps_numpy
from suregrip.perception.terrain_map import DepthView, single_view_map
from suregrip.perception.world_points import near_box, world_points, world_points_numpy
from suregrip.sim.noise import D435iNoise
from tests.test_perception_oblique import rendered


@pytest.mark.parametrize("reduce", [cell_top_medians, cell_top_medians_numpy], ids=["compiled", "numpy"])
def test_cell_top_median_by_hand(reduce):
    # cell 0: 10, 11, 12 (one surface); cell 2: 0, 1, 50, 52 (a rim over a flank, band 5): top cluster 50, 52
    cell = np.array([2, 0, 2, 0, 2, 0, 2], np.int64)
    height = np.array([50, 12, 0, 10, 1, 11, 52], np.int64)
    median, spread = reduce(cell, height, 4, 5)
    assert median[0] == 11 and spread[0] == 2
    assert median[2] == 51 and spread[2] == 52
    assert np.isnan(median[[1, 3]]).all() and np.isnan(spread[[1, 3]]).all()


@pytest.mark.parametrize("seed", range(3))
def test_cell_top_medians_compiled_equals_numpy(seed):
    rng = np.random.default_rng(seed)
    n_cells = 5000
    cell = rng.integers(0, n_cells, 40_000).astype(np.int64)
    height = rng.integers(0, 4000, cell.size).astype(np.int64)
    fast, twin = cell_top_medians(cell, height, n_cells, 300), cell_top_medians_numpy(cell, height, n_cells, 300)
    for a, b in zip(fast, twin, strict=True):
        np.testing.assert_array_equal(a, b)


def _grid(clip: bool) -> Grid:
    """3 x 4 cells of 2 mm, cell [0, 0] centred on world (0, 4); heights in quanta of 0.5 mm above 0."""
    return Grid(0, 2, np.float32(0.5), 3, 4, np.float32(0.0), np.float32(2.0), 4, clip)


@pytest.mark.parametrize("binning", [bin_cells, bin_cells_numpy], ids=["compiled", "numpy"])
def test_bin_cells_by_hand(binning):
    # view 0: two samples in cell [0, 0] (heights 1.0 and 1.5 mm), one in [2, 3]; view 1: one in [0, 0]
    # (2.0 mm),
    # one off the grid (x = 20 mm)
    x = np.array([0.4, -0.6, 6.2, 0.0, 20.0], np.float32)
    y = np.array([4.3, 3.2, 0.1, 4.0, 4.0], np.float32)
    z = np.array([1.0, 1.5, 3.0, 2.0, 9.0], np.float32)
    starts = np.array([0, 3, 5])
    median, spread, views = binning(x, y, z, starts, _grid(clip=False))
    assert median[0] == 3.0 and spread[0] == 2.0       # quanta 2, 3 and 4
    assert median[11] == 6.0 and views[0] == 2 and views[11] == 1
    assert views.sum() == 3 and np.isnan(median[[1, 3, 4]]).all()
    # clipped, the off-grid sample lands in the nearest edge cell, [0, 3]
    median, _, views = binning(x, y, z, starts, _grid(clip=True))
    assert median[3] == 18.0 and views[3] == 1


def test_bin_cells_compiled_equals_numpy_on_oblique_views():
    rs = rendered(35.0, 15.0)
    vv, uu = np.mgrid[0 : rs.intr.height, 0 : rs.intr.width]
    points = []
    for seed in range(2):
        depth_mm = rs.frame(D435iNoise(), seed).astype(np.float64) * rs.intr.depth_scale_mm
        ok = depth_mm > 0
        points.append(rs.pose.to_world(deproject(uu[ok], vv[ok], depth_mm[ok], rs.intr)).astype(np.float32))
    x, y, z = (np.ascontiguousarray(np.concatenate([p[:, i] for p in points])) for i in range(3))
    starts = np.array([0, len(points[0]), x.size])
    for clip in (True, False):   # a grid narrower than the views: samples off it
        grid = Grid(-134, 100, np.float32(1 / 1.5), 200, 300, np.float32(z.min()),
                    np.float32(64.0), 800, clip)
        for fast, twin in zip(bin_cells(x, y, z, starts, grid), bin_cells_numpy(x, y, z, starts, grid), strict=True):
            np.testing.assert_array_equal(fast, twin)


@pytest.mark.parametrize("fill", [fill_gaps, fill_gaps_numpy], ids=["compiled", "numpy"])
def test_fill_gaps_by_hand(fill):
    z = np.full((5, 9), np.nan, np.float32)
    z[2, 0:2] = 0.0
    z[2, 3] = 4.0            # a one-cell gap rising 2 mm a cell: a flank, filled
    z[2, 6:9] = 60.0         # a two-cell gap rising 56 mm: an occlusion edge, left unseen
    z[0, 4], z[4, 4] = 1.0, 5.0   # a three-cell gap down column 4: filled along the column
    z[1, 2], z[3, 2] = 6.0, 6.0   # cell [2, 2] lies in a run of its row and of its column: the mean
    out = fill(z, 3, np.tan(np.deg2rad(80.0)))
    assert out[2, 2] == pytest.approx(0.5 * (2.0 + 6.0))
    assert [out[1, 4], out[2, 4], out[3, 4]] == pytest.approx([2.0, 3.0, 4.0])
    assert np.isnan(out[2, 5])                # neither its row's run (too steep) nor a column's
    assert np.isnan(out[0, 0]) and np.array_equal(out[np.isfinite(z)], z[np.isfinite(z)])


def test_fill_gaps_compiled_equals_numpy_on_an_oblique_map():
    rs = rendered(35.0, 15.0)
    raw = single_view_map(DepthView(rs.frame(), rs.intr, rs.pose))
    relief = raw.relief_mm.copy()
    relief[raw.views == 0] = np.nan           # back to the cells a ray reached
    step = np.tan(np.deg2rad(80.0))
    for gap in (1, 2, 3):
        np.testing.assert_array_equal(fill_gaps(relief, gap, step), fill_gaps_numpy(relief, gap, step))


@pytest.mark.parametrize("as_float", [False, True])
def test_world_points_compiled_equals_numpy_and_deproject(as_float):
    """The compiled deprojection is its numpy twin's to the bit (uint16 counts, or float frames whose
    holes hold 0, NaN, inf or a negative depth), and within 1e-3 mm of geometry.deproject in float64."""
    rs = rendered(35.0, 15.0)
    depth = rs.frame(D435iNoise(), 0)
    if as_float:
        depth = depth.astype(np.float32)
        holes = np.flatnonzero(depth == 0)
        depth.reshape(-1)[holes] = np.array([0, np.nan, np.inf, -5.0], np.float32)[holes % 4]
    fast, twin = world_points(depth, rs.intr, rs.pose), world_points_numpy(depth, rs.intr, rs.pose)
    for f, t in zip(fast, twin, strict=True):
        assert f.dtype == np.float32
        np.testing.assert_array_equal(f, t)
    vv, uu = np.mgrid[0 : rs.intr.height, 0 : rs.intr.width]
    ok = np.isfinite(depth) & (depth > 0)
    truth = rs.pose.to_world(deproject(uu[ok], vv[ok], depth[ok].astype(np.float64) * rs.intr.depth_scale_mm, rs.intr))
    assert fast.x_mm.size == np.count_nonzero(ok) > 0.5 * depth.size
    np.testing.assert_allclose(np.column_stack(fast[:3]), truth, rtol=0, atol=1e-3)
    limit = float(np.median(fast.depth_mm))
    near = fast.depth_mm <= np.float32(limit)
    assert near_box(fast, limit) == (fast.x_mm[near].min(), fast.x_mm[near].max(),
                                     fast.y_mm[near].min(), fast.y_mm[near].max())
