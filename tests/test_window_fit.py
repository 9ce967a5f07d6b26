"""The finger fit's compiled loops against their numpy twins and hand-made truth: the contact
slope's window fits (gripper/window_fit.py) and the tip sweep's first contact (gripper/sweep.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from suregrip.gripper.sweep import first_contact, first_contact_numpy, sweep
from suregrip.gripper.window_fit import window_slopes, window_slopes_numpy

BIN_MM = 0.5


def _windows(seed: int, n_rows: int, n_band: int, empty_share: float):
    """Random fit windows: bins of BIN_MM, counts 0..9 (some empty), heights on noisy lines with kinks."""
    rng = np.random.default_rng(seed)
    start = rng.integers(0, 200, n_rows)
    s = (start[None, :] + np.arange(n_band)[:, None]) * BIN_MM
    contact = s[n_band // 2] + rng.uniform(-BIN_MM, BIN_MM, n_rows)
    slope = np.tan(np.radians(rng.uniform(-80, 80, n_rows)))
    kink = np.tan(np.radians(rng.uniform(-80, 80, n_rows))) * (rng.random(n_rows) < 0.5)
    v = slope * (s - contact) + kink * np.maximum(s - contact - 2.0, 0) + rng.normal(0, 0.3, s.shape)
    weights = rng.integers(0, 10, s.shape).astype(np.float64)
    weights[rng.random(s.shape) < empty_share] = 0.0
    v[weights <= 0] = 0.0
    return weights, s, v, contact


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n_rows=st.integers(1, 60), n_band=st.integers(3, 40),
       empty=st.sampled_from([0.0, 0.2, 0.6, 0.95]))
def test_compiled_window_slopes_are_the_numpy_twin(seed, n_rows, n_band, empty):
    w, s, v, c = _windows(seed, n_rows, n_band, empty)
    got, want = window_slopes(w, s, v, c), window_slopes_numpy(w, s, v, c)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("fit", [window_slopes, window_slopes_numpy], ids=["compiled", "numpy"])
def test_lines_kinks_and_too_few_points(fit):
    s = (np.arange(27)[:, None] + np.array([0, 40, 80])[None, :]) * BIN_MM
    contact = s[13].copy()
    w = np.ones_like(s)
    # row 0: a straight line of slope 2; row 1: the same line bending flat 1 mm past the contact (a
    # hold's top edge): the leading half's slope wins; row 2: only three bins with points: no slope
    v = 2.0 * (s - contact)
    v[:, 1] = np.where(s[:, 1] > contact[1] + 1.0, 2.0, v[:, 1])
    w[:, 2] = 0.0
    w[[3, 9, 20], 2] = 1.0
    out = fit(w, s, v, contact)
    assert out[0] == pytest.approx(2.0, abs=1e-12)
    assert out[1] == pytest.approx(2.0, abs=1e-9)
    assert np.isnan(out[2])


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n_rows=st.integers(1, 50), nan_share=st.sampled_from([0.0, 0.1, 0.5]),
       level=st.floats(-20.0, 80.0))
def test_compiled_first_contact_is_the_exhaustive_search(gripper, seed, n_rows, nan_share, level):
    """The tip sweep stops at the first sample in the surface: the same sample and gaps as testing
    every sample (sweep.first_contact_numpy), on surfaces of steps, slopes and unknown bins."""
    sw = sweep(gripper, 0.1, BIN_MM, 170)
    rng = np.random.default_rng(seed)
    u = np.arange(sw.n_bins) * BIN_MM
    v = (level + rng.uniform(-1, 1, (n_rows, 1)) * u[None, :] * rng.uniform(0, 2, (n_rows, 1))
         + rng.normal(0, 0.5, (n_rows, sw.n_bins))).astype(np.float32)
    v[rng.random(v.shape) < nan_share] = np.nan
    got, want = first_contact(v, sw), first_contact_numpy(v, sw)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)


def test_a_flat_surface_is_met_where_the_tip_reaches_it(gripper):
    """A flat surface h below O is met at the first sample whose tip is at least h down."""
    sw = sweep(gripper, 0.1, BIN_MM, 170)
    for h in (5.0, 20.0, 40.0):
        v = np.full((1, sw.n_bins), h, np.float32)
        first, contact, gaps = first_contact(v, sw)
        j = int(np.argmax(sw.tip_v >= np.float32(h)))
        assert contact[0] and first[0] == j and gaps[1, 0] >= 0 > gaps[0, 0]
