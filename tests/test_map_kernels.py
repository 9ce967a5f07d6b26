"""The wall map's compiled kernels against their plain numpy twins, and both against hand-made truth."""

from __future__ import annotations

import numpy as np
import pytest

from suregrip.perception.cell_bins import cell_top_medians, cell_top_medians_numpy
from suregrip.perception.gap_fill import fill_gaps, fill_gaps_numpy
from suregrip.perception.terrain_map import DepthView, single_view_map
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
