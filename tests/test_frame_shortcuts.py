"""The frame-level shortcuts of the perception pipeline give exactly what the plain computations give.

Each shortcut was taken for speed (handholds.py, localize.py, mask.py): the footprint centroids by
one compiled loop, the mask's clean-up on the box its pixels can reach, wall coordinates by
cv2.multiply with a whole-frame table, the local wall's relief reused for the sections. The plain
versions (a compiled kernel's *_numpy twin beside it, or written out here) are compared with them,
on random inputs and on rendered frames.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from suregrip.perception import handholds as hh
from suregrip.perception.local_wall import above_wall, above_wall_numpy
from suregrip.perception.localize import (
    circle_centre_ab,
    circle_centre_ab_numpy,
    footprint_centroids_ab,
    footprint_centroids_ab_numpy,
    region_near,
    region_near_numpy,
    region_top,
    region_top_numpy,
)
from suregrip.perception.mask import clean_binary_mask, clean_regions, find_regions
from suregrip.sim.noise import D435iNoise
from tests.conftest import climblab, fig7


def _same_regions(got, want) -> None:
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert g.box == w.box and g.area_px == w.area_px
        assert np.array_equal(g.contour, w.contour)
        assert np.array_equal(g.mask, w.mask)


@pytest.mark.parametrize("scene", ["fig7", "testfield"])
def test_compiled_footprint_centroids_match_np_gradient(scene: str) -> None:
    rs = fig7() if scene == "fig7" else climblab("testfield")
    geom = hh.analyse_frame(rs.frame(D435iNoise(), 3), rs.intr, hh.DetectParams(wall="local"), 77.0, rs.pose)
    height, width = geom.raw.shape
    a = geom.rays.coordinate(0, 0, height, 0, width)
    b = geom.rays.coordinate(1, 0, height, 0, width)
    # the pipeline's regions, and rectangles on each edge and corner of the image (one-sided differences)
    regions = [(c.region.box, c.region.mask) for c in geom.candidates]
    rng = np.random.default_rng(0)
    for x, y in ((0, 0), (width - 25, 0), (0, height - 20), (width - 25, height - 20), (100, 0), (0, 100)):
        regions.append(((x, y, 25, 20), rng.random((20, 25)) < 0.7))
    boxes = np.array([box for box, _ in regions], np.int64)
    masks = np.concatenate([m.ravel() for _, m in regions])
    starts = np.concatenate([[0], np.cumsum([m.size for _, m in regions])[:-1]]).astype(np.int64)
    got = footprint_centroids_ab(a, b, masks, boxes, starts)
    want = footprint_centroids_ab_numpy(a, b, masks, boxes, starts)
    assert np.isfinite(want).all()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-4)
    for cand, ab in zip(geom.candidates, want, strict=False):       # the pipeline's own centroid is this one
        assert np.allclose(cand.centroid_ab_mm, ab, rtol=0, atol=1e-4)
    # no area at all (a flat image): NaN, which the pipeline answers with the plain mean
    flat = np.zeros((10, 10), np.float32)
    for centroids in (footprint_centroids_ab, footprint_centroids_ab_numpy):
        assert np.isnan(centroids(flat, flat, np.ones(4, bool), np.array([[3, 3, 2, 2]]), np.zeros(1, np.int64))).all()


def _blobs(seed: int, h: int, w: int) -> np.ndarray:
    """A 0/255 mask with a few rectangles and speckle, anywhere (borders included)."""
    rng = np.random.default_rng(seed)
    m = np.zeros((h, w), np.uint8)
    for _ in range(int(rng.integers(0, 5))):
        y, x = rng.integers(0, h, 2), rng.integers(0, w, 2)
        m[y.min():y.max() + 1, x.min():x.max() + 1] = 255
    m[rng.random((h, w)) < rng.choice([0.0, 0.002, 0.05])] = 255
    return m


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), h=st.integers(8, 120), w=st.integers(8, 120),
       median=st.sampled_from([1, 3, 5, 7]), close=st.sampled_from([1, 3, 9, 11]),
       min_area=st.sampled_from([1, 20, 200]))
def test_clean_regions_on_the_box_is_the_whole_frame(seed, h, w, median, close, min_area) -> None:
    m = _blobs(seed, h, w)
    want = find_regions(clean_binary_mask(m.copy(), median, close), min_area)
    _same_regions(clean_regions(m, median, close, min_area), want)


def test_clean_regions_on_fig7_frames() -> None:
    rs = fig7()
    p = hh.DetectParams()
    for seed in range(3):
        raw = rs.frame(D435iNoise(), seed)
        m = hh.estimate_wall(raw, rs.intr, p, np.array([0.0, -1.0, 0.0])).mask
        assert cv2.boundingRect(m)[2] < raw.shape[1] // 2      # the box is a real saving here
        want = find_regions(clean_binary_mask(m.copy(), p.median_ksize, p.close_ksize), p.min_area_px)
        _same_regions(clean_regions(m, p.median_ksize, p.close_ksize, p.min_area_px), want)


def _plain_coordinate(rays: hh.WallRays, axis: int) -> np.ndarray:
    """z * (column table + row table) - k over the whole frame, in numpy float32."""
    col, row = rays.tables[axis]
    table = (0 if col is None else col[:, None]) + (0 if row is None else row[None, :])
    out = rays.z_mm * np.asarray(table, np.float32)
    k = rays.offsets_mm[axis]
    if k != 0:
        out -= np.float32(k)
    return out


@pytest.mark.parametrize("wall", ["mode", "plane", "local"])
def test_wall_coordinates_and_sampled_relief_are_the_plain_formula(wall: str) -> None:
    rs = climblab("testfield")
    raw = rs.frame(D435iNoise(), 1)
    geom = hh.analyse_frame(raw, rs.intr, hh.DetectParams(wall=wall), 77.0, rs.pose)
    rays = geom.rays
    height, width = raw.shape
    for axis in range(3):
        got = rays.coordinate(axis, 0, height, 0, width)
        assert np.array_equal(got, _plain_coordinate(rays, axis))
        assert np.array_equal(rays.coordinate(axis, 10, 50, 20, 90), got[10:50, 20:90])
    x0, y0, x1, y1 = rays.span
    want = _plain_coordinate(rays, 2)
    if rays.wall_h_mm is not None:
        want = want - rays.wall_h_mm
    assert np.array_equal(rays.h_mm[y0:y1, x0:x1], want[y0:y1, x0:x1])
    assert np.array_equal(rays.band_points().measured, raw > 0)


@pytest.mark.parametrize("scene", ["fig7", "testfield", "testfield_far"])
def test_region_near_depth_and_top_are_the_plain_extremes(scene: str) -> None:
    rs = {"fig7": fig7, "testfield": lambda: climblab("testfield"),
          "testfield_far": lambda: climblab("testfield", 800.0)}[scene]()
    raw = rs.frame(D435iNoise(), 2)
    geom = hh.analyse_frame(raw, rs.intr, hh.DetectParams(wall="local"), 77.0, rs.pose)
    above = geom.above_wall_mm
    regions = [(c.region.box, c.region.mask) for c in geom.candidates]
    # and a region on a hole of the frame (nothing measured: no near depth, no top)
    hole = np.argwhere(raw == 0)
    y, x = hole[len(hole) // 2]
    regions.append(((int(x), int(y), 1, 1), np.ones((1, 1), bool)))
    boxes = np.array([box for box, _ in regions], np.int64)
    masks = np.concatenate([m.ravel() for _, m in regions])
    starts = np.concatenate([[0], np.cumsum([m.size for _, m in regions])[:-1]]).astype(np.int64)
    near, top = region_near(raw, masks, boxes, starts), region_top(above, masks, boxes, starts)
    np.testing.assert_array_equal(near, region_near_numpy(raw, masks, boxes, starts))
    np.testing.assert_array_equal(top, region_top_numpy(above, masks, boxes, starts))
    assert np.isnan(near[-1]) and top[-1] == -np.inf and np.isfinite(near[:-1]).all()
    assert (top[:-1] > 0).all()                   # every candidate stands proud of its wall


@pytest.mark.parametrize("seed", [0, 5])
def test_above_wall_is_the_plain_relief_and_threshold(seed: int) -> None:
    rs = climblab("testfield", 800.0)
    raw = rs.frame(D435iNoise(), seed)
    z = raw.astype(np.float32)
    valid = raw > 0
    wall = (np.random.default_rng(seed).random(raw.shape) * 40 - 10).astype(np.float32)
    d_w = np.float32(812.0)
    above, mask = above_wall(z, valid, d_w, wall, np.float32(4.0))
    want, want_mask = above_wall_numpy(z, valid, d_w, wall, np.float32(4.0))
    assert np.array_equal(above, want) and np.array_equal(mask, want_mask)
    assert np.array_equal(above[valid], (d_w - z[valid]) - wall[valid]) and (above[~valid] == -np.inf).all()
    assert 0 < np.count_nonzero(mask) < mask.size and not valid.all()


def _arc(seed: int, n: int, centre: tuple[float, float], radius: float, span_deg: float, strays: int):
    """Points on an arc of a circle with 0.2 mm noise, and a few strays inside it (a top's rim)."""
    rng = np.random.default_rng(seed)
    t = np.radians(rng.uniform(0.0, span_deg, n))
    a = centre[0] + radius * np.cos(t) + rng.normal(0.0, 0.2, n)
    b = centre[1] + radius * np.sin(t) + rng.normal(0.0, 0.2, n)
    a[:strays] = centre[0] + rng.uniform(-0.5, 0.5, strays) * radius
    b[:strays] = centre[1] + rng.uniform(0.0, 0.5, strays) * radius
    return a.astype(np.float32), b.astype(np.float32)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(12, 400), radius=st.floats(5.0, 80.0),
       span=st.floats(60.0, 360.0), strays=st.integers(0, 6))
def test_compiled_circle_centre_is_its_numpy_twin(seed, n, radius, span, strays) -> None:
    a, b = _arc(seed, n, (40.0, -25.0), radius, span, min(strays, n // 4))
    want = circle_centre_ab_numpy(a, b)
    got = circle_centre_ab(a, b)
    assert (got is None) == (want is None)
    if want is not None:
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_circle_centre_of_a_half_arc_with_strays() -> None:
    """A half arc (the seen side of a hold) fixes the centre, strays and all; degenerate sets give none."""
    a, b = _arc(3, 200, (40.0, -25.0), 30.0, 180.0, 8)
    for fit in (circle_centre_ab, circle_centre_ab_numpy):
        assert np.hypot(*(fit(a, b) - np.array([40.0, -25.0]))) < 0.2
        line = np.linspace(0.0, 50.0, 40)
        assert fit(line, 2.0 * line + 1.0) is None          # collinear
        assert fit(a[:11], b[:11]) is None                  # too few points
