"""The local wall and the split of touching holds, against analytic truth (wall='local').

The local wall is a grey opening of the coarse relief with a flat square larger than any hold: a
tilted plane is its own wall, a dome narrower than the square is removed from it, a gap (pixels
the camera did not measure) does not pull it down. Touching domes are cut along the valley between
them when each rises split_dynamic_mm above the saddle; a bump less prominent than that stays part
of its neighbour. Synthetic reliefs, so every expected value is known in closed form.
"""

from __future__ import annotations

import numpy as np
import pytest

from suregrip.perception.local_wall import cells_to_pixels_linear, coarse_mean, estimate_local_wall, opening_wall
from suregrip.perception.mask import clean_binary_mask
from suregrip.perception.split import (
    hold_markers,
    reconstruct_by_dilation,
    regions_from_labels,
    upsample_cells,
    watershed_labels,
)

H, W = 240, 320


def _grid():
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    return xx, yy


def _dome(xx, yy, x0, y0, radius, height):
    """A spherical-ish cap: height at (x0, y0), 0 beyond radius."""
    r2 = ((xx - x0) ** 2 + (yy - y0) ** 2) / radius**2
    return np.where(r2 < 1, height * (1 - r2), 0).astype(np.float32)


def test_a_tilted_plane_is_its_own_local_wall_and_a_dome_is_removed_from_it():
    xx, yy = _grid()
    plane = (0.08 * xx - 0.05 * yy + 3.0).astype(np.float32)
    relief = plane + _dome(xx, yy, 160, 120, 35, 40.0)
    valid = np.ones((H, W), bool)
    valid[20:40, 250:300] = False                    # a gap the camera did not measure
    relief[~valid] = 0.0
    lw = estimate_local_wall(relief, valid, 4, window_mm=160.0, cell_wall_mm=4.0 * 1.0)
    err = np.abs(lw.wall_mm - plane)
    away = np.hypot(xx - 160, yy - 120) > 55           # off the dome, its smoothing and the lift
    assert err[away].max() <= 1.0, err[away].max()
    # under the dome the wall stays near the plane (the square is wider than the dome): within a
    # tenth of the dome's height
    assert err[~away].max() <= 4.0, err[~away].max()
    above = relief - lw.wall_mm
    assert above[120, 160] == pytest.approx(40.0, abs=4.0)


def test_opening_keeps_a_plateau_wider_than_the_square_and_drops_a_narrower_one():
    f = np.zeros((60, 60), np.float32)
    f[5:15, 5:15] = 10.0       # 10 cells wide: survives a 9-cell opening
    f[40:45, 40:45] = 10.0     # 5 cells wide: removed
    seen = np.ones(f.shape, bool)
    seen[20, 20] = False       # one unseen cell does not win the erosion
    wall = opening_wall(f, seen, 9)
    assert (wall[5:15, 5:15] == 10.0).all()
    assert (wall[40:45, 40:45] == 0.0).all()
    assert wall[20, 20] == 0.0
    unseen = np.zeros(f.shape, bool)
    assert (opening_wall(f, unseen, 9, fallback_mm=-3.0) == -3.0).all()


def test_a_hold_seen_alone_in_a_shadow_does_not_lift_the_wall():
    """An oblique view: a 9-cell hold 20 mm proud, the wall around it lost in its shadow, wall seen
    further off. A window that holds only the lit hold would erode to its top and the dilation would
    spread that over the window; a window seen on less than a quarter of its cells gives no wall."""
    f = np.zeros((80, 80), np.float32)
    seen = np.ones(f.shape, bool)
    seen[:, 35:] = False                 # the shadow
    f[30:39, 55:64] = 20.0
    seen[30:39, 55:64] = True            # the hold's lit side, 81 of a window's 441 cells
    wall = opening_wall(f, seen, 21)
    assert np.abs(wall[seen]).max() == 0.0      # the wall is the seen wall's, under the hold too
    lifted = opening_wall(f, seen, 21, min_seen_share=0.0)
    assert (lifted[30:39, 55:64] == 20.0).all()  # what any window's support would give


def test_reconstruction_by_dilation_floods_only_the_domes_a_marker_touches():
    mask = np.zeros((40, 60), np.float32)
    mask[5:15, 5:15] = 8.0
    mask[20:30, 30:50] = 6.0
    mask[24:26, 38:42] = 9.0        # a peak inside the second plateau
    marker = np.zeros_like(mask)
    marker[10, 10] = 3.0            # touches the first plateau only
    rec = reconstruct_by_dilation(marker, mask)
    assert (rec[5:15, 5:15] == 3.0).all()                   # flooded to the marker's level, capped by the mask
    assert (rec[20:30, 30:50] == 0.0).all()                 # no marker: stays empty
    assert (rec <= mask).all()


def _two_domes(saddle_drop_mm: float):
    """Two domes 40 mm tall, side by side: their sum dips saddle_drop_mm between them."""
    xx, yy = _grid()
    a = _dome(xx, yy, 110, 120, 70, 40.0)
    b = _dome(xx, yy, 210, 120, 70, 40.0)
    relief = np.maximum(a, b)
    saddle = float(relief[120, 160])
    return relief, 40.0 - saddle


def test_touching_domes_get_one_marker_each_and_a_cut_in_the_valley():
    relief, drop = _two_domes(0)
    assert drop > 5.0                                        # each rises more than split_dynamic_mm
    seen = np.ones(relief.shape, bool)
    n, markers = hold_markers(relief, seen, dynamic_mm=5.0, cap_mm=2.0, min_height_mm=8.0)
    assert n == 2
    peaks = {int(markers[120, 110]), int(markers[120, 210])}
    assert peaks == {1, 2}
    inside = relief > 4.0
    labels = watershed_labels(relief, inside | (markers > 0), markers, n, scale_mm=0.25)
    left, right = int(labels[120, 110]), int(labels[120, 210])
    assert {left, right} == {1, 2}
    cut = np.flatnonzero(np.diff(labels[120, 100:220]) != 0) + 100
    assert len(cut) >= 1 and all(abs(c - 160) <= 3 for c in cut), cut
    assert (labels[~inside & (markers == 0)] == 0).all()

    mask = clean_binary_mask(np.where(inside, 255, 0).astype(np.uint8), 5, 9)
    regions = regions_from_labels(mask, labels, n, 200, 1)
    assert len(regions) == 2
    xs = sorted(r.box[0] + r.box[2] / 2 for r in regions)
    assert xs[0] < 160 < xs[1]


def test_a_bump_less_prominent_than_the_dynamic_is_not_split_off():
    xx, yy = _grid()
    relief = np.maximum(_dome(xx, yy, 150, 120, 80, 40.0), _dome(xx, yy, 190, 120, 30, 33.0))
    n, _ = hold_markers(relief, np.ones(relief.shape, bool), dynamic_mm=5.0, cap_mm=2.0, min_height_mm=8.0)
    assert n == 1


def test_cell_upsampling_and_block_means_are_the_plain_definitions():
    """upsample_cells: pixel (x, y) takes cell (x // c, y // c); coarse_mean: the mean of each block's
    valid pixels (edge blocks cut by the frame), seen where a twentieth of its pixels are valid, and
    the same with values already zero where invalid; cells_to_pixels_linear: a pixel at a cell's
    centre has that cell's value."""
    rng = np.random.default_rng(6)
    for _ in range(120):
        cell = int(rng.integers(1, 8))
        height, width = int(rng.integers(1, 120)), int(rng.integers(1, 150))
        hc, wc = -(-height // cell), -(-width // cell)
        small = rng.integers(0, 256, (hc, wc)).astype(np.uint8)
        yy, xx = np.mgrid[0:height, 0:width]
        full = upsample_cells(small, cell, width, height)
        assert full.flags.c_contiguous and np.array_equal(full, small[yy // cell, xx // cell])

        values = (rng.standard_normal((height, width)) * 20).astype(np.float32)
        valid = rng.random((height, width)) > rng.choice([0.0, 0.5, 0.97])
        mean, seen = coarse_mean(values, valid, cell)
        assert mean.shape == seen.shape == (hc, wc)
        for i, j in zip(rng.integers(0, hc, 6), rng.integers(0, wc, 6), strict=True):
            block = (slice(i * cell, (i + 1) * cell), slice(j * cell, (j + 1) * cell))
            ok = valid[block]
            assert seen[i, j] == (ok.mean() > 0.05 if cell > 1 else ok.any())
            if seen[i, j]:
                np.testing.assert_allclose(mean[i, j], values[block][ok].mean(), rtol=1e-5, atol=1e-4)
            else:
                assert np.isnan(mean[i, j])
        zeroed = np.where(valid, values, np.float32(0))
        mean_z, seen_z = coarse_mean(zeroed, valid, cell, zero_where_invalid=True)
        assert np.array_equal(seen_z, seen) and np.array_equal(mean_z, mean, equal_nan=True)
        if cell % 2:
            wall = cells_to_pixels_linear(np.nan_to_num(mean), cell, width, height)
            assert wall.shape == (height, width) and wall.flags.c_contiguous
            c = cell // 2
            centres = np.nan_to_num(mean)[: -(-(height - c) // cell), : -(-(width - c) // cell)]
            np.testing.assert_allclose(wall[c::cell, c::cell], centres, rtol=1e-6, atol=1e-4)
