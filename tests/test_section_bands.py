"""The compiled band test and binning (perception/band_bins.py) against its plain numpy twin.

The sections only look at a pixel rectangle per (hold, plane) that bounds the band and the reach
at the window's depths (sections.band_rects), and on a square wall only at the part of each row
the band's image can reach at those depths. The twin tests every pixel of the whole window in
numpy float32 and bincounts the points: the bins must be the same, to the last bit, on flat
boards and on natural terrain, and the profiles built on them must be the plain definitions.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from suregrip.gripper.evaluate import section_spec
from suregrip.perception import sections
from suregrip.perception.band_bins import (
    Bands,
    Bins,
    RowCuts,
    bin_bands,
    bin_bands_numpy,
    finish_profiles,
    finish_profiles_numpy,
)
from suregrip.perception.handholds import analyse_frame
from suregrip.perception.params import DetectParams
from suregrip.sim.noise import D435iNoise
from tests.conftest import climblab, cone, fig7

SCENES = {"fig7": fig7, "cone70": lambda: cone(70.0), "testfield": lambda: climblab("testfield"),
          "testfield_far": lambda: climblab("testfield", 800.0)}


def _setup(gripper, scene: str, seed: int):
    params = DetectParams()
    rs = SCENES[scene]()
    geom = analyse_frame(rs.frame(D435iNoise(), seed), rs.intr, params, gripper.reach_mm, rs.pose)
    assert geom.candidates
    spec = section_spec(geom, gripper, params)
    lam = np.deg2rad(np.asarray(spec.plane_angles_deg, np.float64))
    cos, sin = np.cos(lam).astype(np.float32), np.sin(lam).astype(np.float32)
    n_half = int(np.ceil(spec.half_length_mm / spec.bin_mm))
    return geom, spec, cos, sin, n_half


def _bands(rects, z_range, centres, cos, sin, half_band, reach, bin_mm, n_half) -> Bands:
    return Bands(np.ascontiguousarray(rects.reshape(-1, 4)), z_range, centres, cos, sin, np.float32(half_band),
                 reach, np.float32(bin_mm), n_half, 2 * n_half + 2)


def _empty_bins(bands: Bands) -> Bins:
    size = bands.rects.shape[0] * bands.stride
    return Bins(np.zeros(size, np.int64), np.zeros(size), np.zeros(size))


@pytest.mark.parametrize("scene", list(SCENES))
@pytest.mark.parametrize("seed", [0, 3])
def test_compiled_bins_are_the_plain_band_points(gripper, scene, seed):
    geom, spec, cos, sin, n_half = _setup(gripper, scene, seed)
    bin_mm, half_band = spec.bin_mm, spec.band_mm / 2
    reach = n_half * bin_mm + bin_mm / 2
    windows = np.array([c.window for c in geom.candidates], np.int64)
    centres = np.array([c.centroid_ab_mm for c in geom.candidates], np.float32)
    rects, z_range = sections.band_rects(geom.rays, windows, centres, cos, sin, half_band, reach)
    whole = np.repeat(windows[:, None, :], len(cos), axis=1)

    def area(r):
        return np.maximum(r[..., 2] - r[..., 0], 0) * np.maximum(r[..., 3] - r[..., 1], 0)

    # the rectangles are real cuts (else this test proves little) and stay inside the windows
    assert area(rects).sum() < 0.8 * area(whole).sum()
    assert (rects[..., :2] >= whole[..., :2]).all() and (rects[..., 2:] <= whole[..., 2:]).all()
    # the numpy twin tests every pixel of each whole window; the compiled loop only the cut rectangles
    points = geom.rays.band_points()
    want = _empty_bins(_bands(whole, z_range, centres, cos, sin, half_band, reach, bin_mm, n_half))
    bin_bands_numpy(points, _bands(whole, z_range, centres, cos, sin, half_band, reach, bin_mm, n_half), want)
    assert want.count.sum() > 100 * len(geom.candidates)
    cuts = geom.rays.row_cuts()
    for enabled in (True, False):       # the row cuts of a square wall, and the whole rectangles
        bands = _bands(rects, z_range, centres, cos, sin, half_band, reach, bin_mm, n_half)
        got = _empty_bins(bands)
        bin_bands(points, bands, RowCuts(cuts.camera, cuts.enabled and enabled), got)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n_rows=st.integers(1, 6), n_half=st.integers(1, 40),
       fill=st.floats(0.0, 1.0), smooth_half=st.integers(0, 6), cover_half=st.integers(0, 4))
def test_finish_profiles_is_its_numpy_twin(seed, n_rows, n_half, fill, smooth_half, cover_half):
    """Random bins (rows with no, one or many filled bins; counts, measured counts, sums) give the same
    means, bridged and smoothed profiles and coverage in the kernel and its twin."""
    rng = np.random.default_rng(seed)
    stride, n_bins = 2 * n_half + 2, 2 * n_half + 1
    count = np.where(rng.random(n_rows * stride) < fill, rng.integers(1, 6, n_rows * stride), 0).astype(np.int64)
    count_obs = np.minimum(count, rng.integers(0, 3, count.size)).astype(np.float64)
    sums = count * rng.normal(10.0, 8.0, count.size)
    got = finish_profiles(count, sums, count_obs, n_rows, n_bins, stride, smooth_half, cover_half)
    want = finish_profiles_numpy(count, sums, count_obs, n_rows, n_bins, stride, smooth_half, cover_half)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(np.isnan(got[1]), np.isnan(want[1]))
    np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got[2], want[2])


def test_finish_profiles_bridges_and_smooths_by_hand():
    """One row of 7 bins: filled at 1 (2 mm) and 4 (8 mm), measured at 4; a 3-bin mean, coverage of 1."""
    count = np.array([0, 1, 0, 0, 2, 0, 0, 0], np.int64)            # stride 8: 7 bins and the spare
    sums = np.array([0, 2.0, 0, 0, 16.0, 0, 0, 0])
    count_obs = np.array([0, 0, 0, 0, 1.0, 0, 0, 0])
    for finish in (finish_profiles, finish_profiles_numpy):
        mean, smooth, covered = finish(count, sums, count_obs, 1, 7, 8, 1, 1)
        np.testing.assert_array_equal(mean[0], [np.nan, 2, np.nan, np.nan, 8, np.nan, np.nan])
        # bridged: nan 2 4 6 8 nan nan; the mean of the finite ones within a bin either side
        np.testing.assert_allclose(smooth[0], [np.nan, 3, 4, 6, 7, np.nan, np.nan], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(covered[0], [0, 0, 0, 1, 1, 1, 0])


@pytest.mark.parametrize("scene", ["fig7", "testfield_far"])
def test_profiles_are_the_plain_definitions(gripper, scene):
    geom, spec, cos, sin, n_half = _setup(gripper, scene, 1)
    cands = geom.candidates
    prof = sections.stacked_window_profiles(geom.rays, [c.window for c in cands], [c.centroid_ab_mm for c in cands],
                                            spec)
    bin_mm, half_band = spec.bin_mm, spec.band_mm / 2
    reach = n_half * bin_mm + bin_mm / 2
    windows = np.array([c.window for c in cands], np.int64)
    centres = np.array([c.centroid_ab_mm for c in cands], np.float32)
    whole = np.repeat(windows[:, None, :], len(cos), axis=1)
    bands = _bands(whole, np.zeros((len(cands), 2)), centres, cos, sin, half_band, reach, bin_mm, n_half)
    count, count_obs, sums = bins = _empty_bins(bands)
    bin_bands_numpy(geom.rays.band_points(), bands, bins)
    n_rows = len(cands) * len(cos)
    mean, smooth, covered = finish_profiles_numpy(count, sums, count_obs, n_rows, 2 * n_half + 1, 2 * n_half + 2,
                                                  int(round(spec.smooth_mm / 2 / bin_mm)),
                                                  int(np.ceil(spec.cover_mm / bin_mm)))
    np.testing.assert_array_equal(prof.h_mean_mm, mean)
    np.testing.assert_array_equal(np.isnan(prof.h_smooth_mm), np.isnan(smooth))
    np.testing.assert_allclose(prof.h_smooth_mm, smooth, rtol=0, atol=1e-9)   # a running sum, not a fresh one
    np.testing.assert_array_equal(prof.covered, covered)
    assert np.isfinite(smooth).sum() > 0.5 * smooth.size and not covered.all()
