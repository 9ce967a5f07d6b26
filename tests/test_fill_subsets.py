"""hole_fill_values on a subset of the holes gives the whole-image fill at those holes (fill.py),
and the whole-image fill is its numpy twin's, bit for bit, and the definition's (np.interp per line).

The pipeline asks only for the holes inside its candidate windows; a window's holes may be separated
from the nearest measured pixel by a wide stretch of holes it did not list (the no-data background
around a distant field), and the values must still be bit-identical to filling every hole.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from suregrip.perception.fill import fill_holes, fill_holes_numpy, hole_fill_values
from suregrip.sim.noise import D435iNoise
from tests.conftest import climblab


def _frame(seed: int, h: int, w: int, kind: int) -> np.ndarray:
    """uint16 depth with speckle, blobs, hole rows/columns, holed borders or a no-data background."""
    rng = np.random.default_rng(seed)
    z = rng.integers(1, 5000, (h, w)).astype(np.uint16)
    z[rng.random((h, w)) < rng.choice([0.0, 0.05, 0.3, 0.8])] = 0
    if kind >= 1:
        for _ in range(int(rng.integers(1, 5))):
            y, x = rng.integers(0, h, 2), rng.integers(0, w, 2)
            z[y.min():y.max() + 1, x.min():x.max() + 1] = 0
    if kind >= 2:
        z[rng.integers(0, h, 2)] = 0
        z[:, rng.integers(0, w, 2)] = 0
    if kind >= 3:
        z[0] = 0
        z[:, -1] = 0
    if kind == 4:                     # a measured island in a no-data background
        y, x = rng.integers(0, h, 2), rng.integers(0, w, 2)
        island = z[y.min():y.max() + 1, x.min():x.max() + 1].copy()
        z[:] = 0
        z[y.min():y.max() + 1, x.min():x.max() + 1] = island
    return z


def _check_subsets(depth: np.ndarray, subsets: list[np.ndarray], scale: float = 1.0,
                   valid: np.ndarray | None = None) -> None:
    """The complete fill is the numpy twin's, and each subset's values equal it at those holes, to the bit."""
    flat = depth.reshape(-1)
    valid_flat = None if valid is None else valid.reshape(-1)
    holes = np.flatnonzero(~valid_flat if valid is not None else ~((flat > 0) & np.isfinite(flat)))
    if holes.size == 0:
        return
    whole = hole_fill_values(flat, holes, depth.shape, scale, valid_flat)
    twin = fill_holes_numpy(depth, valid, scale).reshape(-1)[holes]
    assert np.array_equal(twin, whole, equal_nan=True)
    for sub in subsets:
        sub = np.intersect1d(sub, holes)
        if sub.size:
            got = hole_fill_values(flat, sub, depth.shape, scale, valid_flat)
            assert got.dtype == np.float64
            assert np.array_equal(got, whole[np.searchsorted(holes, sub)], equal_nan=True)


def _window_holes(depth: np.ndarray, windows: list[tuple[int, int, int, int]]) -> np.ndarray:
    """Sorted flat indices of the holes inside the union of windows (x0, y0, x1, y1), exclusive."""
    inside = np.zeros(depth.shape, bool)
    for x0, y0, x1, y1 in windows:
        inside[y0:y1, x0:x1] = True
    return np.flatnonzero(inside & (depth == 0))


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 48), st.integers(1, 48), st.integers(0, 2**32 - 1), st.integers(0, 4),
       st.sampled_from([1.0, 0.1, 1.7]), st.booleans())
def test_any_subset_gets_the_whole_image_fill(h, w, seed, kind, scale, as_float):
    z = _frame(seed, h, w, kind)
    rng = np.random.default_rng(seed + 1)
    holes = np.flatnonzero(z == 0)
    subsets = [holes[rng.random(holes.size) < f] for f in (0.02, 0.3, 0.9)]
    subsets += [holes[rng.integers(0, holes.size, 1)]] if holes.size else []
    rects = []
    for _ in range(2):
        x0, y0 = int(rng.integers(0, w)), int(rng.integers(0, h))
        rects.append((x0, y0, x0 + int(rng.integers(1, w + 1)), y0 + int(rng.integers(1, h + 1))))
    subsets += [_window_holes(z, [r]) for r in rects] + [_window_holes(z, rects)]
    if as_float:    # float frames: holes may hold 0, negative, NaN or inf
        zf = z.astype(np.float32)
        zf.reshape(-1)[holes] = rng.choice(np.array([0, -1, np.nan, np.inf], np.float32), holes.size)
        with np.errstate(invalid="ignore"):
            _check_subsets(zf, subsets, scale)
    else:
        _check_subsets(z, subsets, scale)


@pytest.mark.parametrize("seed", range(4))
def test_given_validity_mask(seed):
    """A valid mask overrides the depth: holes that hold a stale depth are still filled across."""
    z = _frame(seed, 40, 56, seed % 5).astype(np.float32) + 3.0
    valid = _frame(seed, 40, 56, seed % 5) > 0
    holes = np.flatnonzero(~valid)
    rng = np.random.default_rng(seed)
    _check_subsets(z, [holes[rng.random(holes.size) < f] for f in (0.1, 0.5)], 1.0, valid)


def _field_in_background(seed: int) -> tuple[np.ndarray, list[tuple[int, int, int, int]]]:
    """A 480 x 640 frame: a speckled field far from the borders in a no-data background, and windows
    on the field's edges, so the listed holes' bounds sit on long stretches of unlisted holes."""
    rng = np.random.default_rng(seed)
    z = np.zeros((480, 640), np.uint16)
    z[140:340, 200:460] = rng.integers(800, 1200, (200, 260))
    z[rng.random(z.shape) < 0.05] = 0
    z[200:220, 300:360] = 0                              # a blob inside the field
    z[150:330, 455:460] = 0                              # a shadow at its right edge
    windows = [(180, 120, 240, 180), (420, 300, 500, 360), (300, 320, 380, 400), (0, 0, 30, 30),
               (330, 190, 370, 230), (440, 150, 470, 200)]
    return z, windows


@pytest.mark.parametrize("seed", range(3))
def test_window_holes_across_a_wide_background(seed):
    z, windows = _field_in_background(seed)
    sub = _window_holes(z, windows)
    h, w = z.shape
    rows, cols = np.divmod(sub, w)
    # the scenario: listed holes whose nearest measurement along the row is far beyond the window
    far = [(r, c) for r, c in zip(rows, cols, strict=True) if c >= 460 and not (z[r, c:] > 0).any()]
    assert far and max(r for r, _ in far) >= 300
    _check_subsets(z, [sub] + [_window_holes(z, [win]) for win in windows], 0.1)


def test_climblab_far_field_windows():
    """The rendered test field at 0.8 m, mostly no-data background: holes in a grid of windows."""
    rs = climblab("testfield", 800.0)
    raw = rs.frame(D435iNoise(), 3)
    h, w = raw.shape
    windows = [(x, y, x + 70, y + 60) for x in range(0, w - 70, 90) for y in range(0, h - 60, 80)]
    _check_subsets(raw, [_window_holes(raw, windows), _window_holes(raw, windows[::3])], rs.intr.depth_scale_mm)


def _reference(z: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """fill_holes by its definition, line by line (slow, for small frames)."""
    out = np.full(z.shape, np.nan)
    lines = {0: np.full(z.shape, np.nan), 1: np.full(z.shape, np.nan)}
    for axis, fill in lines.items():
        zz, vv, ff = (z, valid, fill) if axis == 0 else (z.T, valid.T, fill.T)
        for zl, vl, fl in zip(zz, vv, ff, strict=True):
            idx = np.flatnonzero(vl)
            if idx.size:
                fl[:] = np.interp(np.arange(zl.size), idx, zl[idx].astype(np.float64))
    both = np.fmax(lines[0], lines[1])
    out[~valid] = both[~valid]
    out[valid] = z[valid]
    return out


@pytest.mark.parametrize("seed", range(20))
def test_fill_matches_its_definition(seed):
    z = _frame(seed, 17 + seed, 23, seed % 5)
    valid = z > 0
    got = fill_holes(z.astype(np.float32), valid)
    assert np.allclose(got, _reference(z.astype(np.float32), valid), rtol=1e-6, equal_nan=True)
