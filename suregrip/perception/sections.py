"""Cross-sections of the surface through a handhold centroid, one per opposing finger pair.

Points are wall-frame (a right, b up, h relief) so sections are metric and free of perspective:
u runs along the section line from the centre, and every point within half a band of the line
falls into a u bin of bin_mm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SectionProfiles:
    """Relief along each section: raw bin means and counts, and a gap-filled smoothed profile."""

    u_mm: np.ndarray          # (B,) bin centres, symmetric about 0
    bin_mm: float
    h_mean_mm: np.ndarray     # (P, B) mean relief per bin, NaN where empty
    count: np.ndarray         # (P, B) points per bin
    count_observed: np.ndarray  # (P, B) points per bin the camera measured (not hole-filled)
    h_smooth_mm: np.ndarray   # (P, B) gaps bridged linearly, box-smoothed; NaN beyond the data
    covered: np.ndarray       # (P, B) bool: a measured point lies within cover_mm of the bin

    @property
    def half(self) -> int:
        return (len(self.u_mm) - 1) // 2


def _box_smooth(values: np.ndarray, half_width: int) -> np.ndarray:
    """NaN-aware moving average along the last axis."""
    if half_width <= 0:
        return values
    ok = np.isfinite(values)
    v = np.where(ok, values, 0.0)
    pad = ((0, 0), (half_width + 1, half_width))
    cs = np.cumsum(np.pad(v, pad), axis=1)
    cn = np.cumsum(np.pad(ok.astype(np.float64), pad), axis=1)
    k = 2 * half_width + 1
    s = cs[:, k:] - cs[:, :-k]
    n = cn[:, k:] - cn[:, :-k]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = s / n
    return np.where(ok, out, np.nan)


def section_profiles(points_wall_mm: np.ndarray, observed: np.ndarray, centre_ab_mm: np.ndarray,
                     plane_angles_deg: np.ndarray, half_length_mm: float, band_mm: float,
                     bin_mm: float = 0.5, smooth_mm: float = 3.0, cover_mm: float = 2.0) -> SectionProfiles:
    """Bin points near each section line by their position u along it."""
    n_half = int(np.ceil(half_length_mm / bin_mm))
    n_bins = 2 * n_half + 1
    u_grid = (np.arange(n_bins) - n_half) * bin_mm
    lam = np.deg2rad(np.asarray(plane_angles_deg, dtype=np.float64))
    reach = n_half * bin_mm + bin_mm / 2
    da = points_wall_mm[:, 0] - np.float32(centre_ab_mm[0])
    db = points_wall_mm[:, 1] - np.float32(centre_ab_mm[1])
    near = np.flatnonzero(da * da + db * db <= reach * reach)
    da, db = da[near], db[near]
    cos = np.cos(lam).astype(np.float32)[:, None]
    sin = np.sin(lam).astype(np.float32)[:, None]
    across = cos * db - sin * da                      # (P, N) distance from each section line
    plane_idx, k = np.nonzero(np.abs(across) <= band_mm / 2)
    along = cos[plane_idx, 0] * da[k] + sin[plane_idx, 0] * db[k]
    flat = plane_idx * n_bins + np.rint(along / bin_mm).astype(np.int64) + n_half
    pt_idx = near[k]
    size = len(lam) * n_bins
    h = points_wall_mm[pt_idx, 2]
    count = np.bincount(flat, minlength=size).reshape(len(lam), n_bins)
    count_obs = np.bincount(flat, weights=observed[pt_idx], minlength=size)
    sums = np.bincount(flat, weights=h, minlength=size).reshape(len(lam), n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = sums / count
    filled = np.full_like(mean, np.nan)
    for p in range(len(lam)):   # one np.interp per plane (five calls), not per point
        have = np.flatnonzero(count[p] > 0)
        if len(have) >= 2:
            span = slice(have[0], have[-1] + 1)
            filled[p, span] = np.interp(np.arange(have[0], have[-1] + 1), have, mean[p, have])
    smooth = _box_smooth(filled, int(round(smooth_mm / 2 / bin_mm)))
    count_obs = count_obs.reshape(len(lam), n_bins)
    near = _box_smooth((count_obs > 0).astype(np.float64), int(np.ceil(cover_mm / bin_mm)))
    return SectionProfiles(u_grid, bin_mm, mean, count, count_obs, smooth, near > 0)
