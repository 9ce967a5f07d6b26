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

from suregrip.gripper.evaluate import section_spec
from suregrip.perception import sections
from suregrip.perception.band_bins import Bands, Bins, RowCuts, bin_bands, bin_bands_numpy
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


def _plain_profiles(count, count_obs, sums, n_rows, n_half, smooth_half, cover_half):
    """np.interp between the filled bins of each row, a NaN-aware mean of 2 smooth_half + 1 bins, a
    max filter of 2 cover_half + 1 bins of the measured flags."""
    stride, n_bins = 2 * n_half + 2, 2 * n_half + 1
    c = count.reshape(n_rows, stride)[:, :n_bins]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = sums.reshape(n_rows, stride)[:, :n_bins] / c
    smooth = np.full_like(mean, np.nan)
    covered = np.zeros(mean.shape, bool)
    idx = np.arange(n_bins)
    for r in range(n_rows):
        have = np.flatnonzero(c[r] > 0)
        if have.size >= 2:
            filled = np.interp(idx, have, mean[r, have], left=np.nan, right=np.nan)
            for j in range(n_bins):
                if np.isfinite(filled[j]):
                    part = filled[max(j - smooth_half, 0): j + smooth_half + 1]
                    smooth[r, j] = part[np.isfinite(part)].mean()
        obs = np.flatnonzero(count_obs.reshape(n_rows, stride)[r, :n_bins] > 0)
        for j in obs:
            covered[r, max(j - cover_half, 0): j + cover_half + 1] = True
    return mean, smooth, covered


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
    mean, smooth, covered = _plain_profiles(count, count_obs, sums, n_rows, n_half,
                                            int(round(spec.smooth_mm / 2 / bin_mm)),
                                            int(np.ceil(spec.cover_mm / bin_mm)))
    np.testing.assert_array_equal(prof.h_mean_mm, mean)
    np.testing.assert_array_equal(np.isnan(prof.h_smooth_mm), np.isnan(smooth))
    np.testing.assert_allclose(prof.h_smooth_mm, smooth, rtol=0, atol=1e-9)   # a running sum, not a fresh one
    np.testing.assert_array_equal(prof.covered, covered)
    assert np.isfinite(smooth).sum() > 0.5 * smooth.size and not covered.all()
