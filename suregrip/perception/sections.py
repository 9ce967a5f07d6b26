"""Cross-sections of the surface through a handhold centroid, one per opposing finger pair.

Points are wall-frame (a right, b up, h relief) so sections are metric and free of perspective:
u runs along the section line from the centre, and every point within half a band of the line
falls into a u bin of bin_mm.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import cv2
import numpy as np

if TYPE_CHECKING:
    from suregrip.perception.handholds import WallRays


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


def _dilate(flags: np.ndarray, half_width: int) -> np.ndarray:
    """True where any flag lies within half_width bins along the last axis."""
    if half_width <= 0:
        return flags.copy()
    kernel = np.ones((1, 2 * half_width + 1), np.uint8)
    return cv2.dilate(flags.view(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0).view(bool)


@lru_cache(maxsize=16)
def _u_grid(n_half: int, bin_mm: float) -> np.ndarray:
    """Bin centres (read-only, shared by every profile of that size)."""
    u = (np.arange(2 * n_half + 1) - n_half) * bin_mm
    u.flags.writeable = False
    return u


@lru_cache(maxsize=16)
def _unit_cached(plane_angles: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """_unit in float32 for a gripper's planes, once per gripper rather than once per frame."""
    lam = np.deg2rad(np.asarray(plane_angles, dtype=np.float64))
    cos, sin = np.cos(lam).astype(np.float32), np.sin(lam).astype(np.float32)
    cos.flags.writeable = sin.flags.writeable = False
    return cos, sin


def _unit(plane_angles_deg: np.ndarray, dtype: np.dtype) -> tuple[np.ndarray, np.ndarray]:
    """Direction (cos, sin) of each section line in the wall plane."""
    lam = np.deg2rad(np.asarray(plane_angles_deg, dtype=np.float64))
    return np.cos(lam).astype(dtype), np.sin(lam).astype(dtype)


def _band_hits(a: np.ndarray, b: np.ndarray, cos: np.ndarray, sin: np.ndarray, half_band_mm: float,
               centre: tuple[float, float] = (0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """(plane, flat point index) of every point within half a band of a section line through centre.

    a, b: C-contiguous wall coordinates, any shape (flattened). One fused multiply-add per plane
    over all points (cv2.addWeighted, the centre folded into its offset); plane-major order, as
    np.nonzero of (P, N).
    """
    n = a.size
    if n == 0:
        empty = np.zeros(0, np.int64)
        return empty, empty
    a2 = a.reshape(-1, a.shape[-1]) if a.ndim > 1 else a.reshape(1, -1)
    b2 = b.reshape(a2.shape)
    within = np.empty((len(cos), n), bool)
    for p in range(len(cos)):
        c, s = float(cos[p]), float(sin[p])
        across = cv2.addWeighted(b2, c, a2, -s, -(c * centre[1] - s * centre[0]))
        np.abs(across, out=across)
        np.less_equal(across.reshape(-1), half_band_mm, out=within[p])
    return np.divmod(np.flatnonzero(within), n)


def _band_points(da: np.ndarray, db: np.ndarray, cos: np.ndarray, sin: np.ndarray, half_band_mm: float,
                 reach_mm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(plane, point index, position along the line) of the points in a band and within reach."""
    plane, k = _band_hits(da, db, cos, sin, half_band_mm)
    x, y = da.reshape(-1).take(k), db.reshape(-1).take(k)
    near = np.flatnonzero(x * x + y * y <= reach_mm * reach_mm)
    plane, x, y = plane.take(near), x.take(near), y.take(near)
    along = cos[plane] * x + sin[plane] * y
    return plane, k.take(near), along


def _profiles(plane: np.ndarray, along: np.ndarray, h: np.ndarray, observed: np.ndarray, n_planes: int,
              n_half: int, bin_mm: float, smooth_mm: float, cover_mm: float) -> SectionProfiles:
    """Bin the section points and derive the smoothed, gap-filled profiles (any number of planes).

    The planes are processed end to end, each followed by one spare bin that is always an empty
    knot (NaN): a single np.interp then bridges the gaps of every plane without ever bridging one
    plane into the next, with np.interp's arithmetic, as the per-plane calls it replaces.
    """
    n_bins = 2 * n_half + 1
    stride = n_bins + 1
    u_grid = _u_grid(n_half, bin_mm)
    size = n_planes * stride
    flat = np.rint(along / bin_mm).astype(np.int64)
    flat += plane * stride + n_half
    count = np.bincount(flat, minlength=size).reshape(n_planes, stride)
    count_obs = np.bincount(flat, weights=observed, minlength=size).reshape(n_planes, stride)
    sums = np.bincount(flat, weights=h, minlength=size).reshape(n_planes, stride)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = sums / count                                   # NaN where empty (0 / 0), so in the spare bins
    have = count > 0
    have[:, n_bins] = True
    knots = np.flatnonzero(have)
    gaps = np.flatnonzero(~have)
    filled = mean.copy()
    if gaps.size:
        mean_flat = mean.reshape(-1)
        filled.reshape(-1)[gaps] = np.interp(gaps, knots, mean_flat.take(knots), left=np.nan, right=np.nan)
    lonely = np.count_nonzero(have, axis=1) < 3               # the spare bin and one more: no profile
    if lonely.any():
        filled[lonely] = np.nan
    smooth = _nan_box_mean(filled, int(round(smooth_mm / 2 / bin_mm)))
    covered = _dilate(count_obs > 0, int(np.ceil(cover_mm / bin_mm)))
    keep = (slice(None), slice(0, n_bins))
    return SectionProfiles(u_grid, bin_mm, mean[keep].copy(), count[keep].copy(), count_obs[keep].copy(),
                           smooth[keep].copy(), covered[keep].copy())


def _nan_box_mean(values: np.ndarray, half_width: int) -> np.ndarray:
    """NaN-aware moving average along the last axis: the mean of the finite values within half_width
    bins, NaN where the value itself is NaN. Two cv2 running box sums (values, and how many)."""
    if half_width <= 0:
        return values
    ok = np.isfinite(values)
    k = (2 * half_width + 1, 1)
    total = cv2.boxFilter(np.where(ok, values, 0.0), -1, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
    count = cv2.boxFilter(ok.view(np.uint8), cv2.CV_64F, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = total / count
    out += values * 0.0                                       # NaN where the input is NaN, else + 0
    return out


def stacked_window_profiles(rays: WallRays, windows: list[tuple[int, int, int, int]],
                            centres_ab_mm: list[np.ndarray], plane_angles_deg: np.ndarray,
                            half_length_mm: float, band_mm: float, bin_mm: float = 0.5,
                            smooth_mm: float = 3.0, cover_mm: float = 2.0,
                            wall_ab_mm: list | None = None) -> SectionProfiles:
    """Section profiles of several holds at once, straight from the hole-filled depth of the frame.

    Hold i owns rows i*P .. i*P + P - 1 (split_profiles cuts them apart). Per window only the band
    test touches every pixel (wall_ab_mm: the windows' wall coordinates a, b if already computed);
    everything after it (reach, relief, observed flag, binning) runs once for the few selected
    points of all holds together.
    """
    n_half = int(np.ceil(half_length_mm / bin_mm))
    reach = n_half * bin_mm + bin_mm / 2
    cos, sin = _unit_cached(tuple(np.asarray(plane_angles_deg, dtype=np.float64).tolist()))
    n_planes = len(cos)
    width = rays.z_mm.shape[1]
    parts = []
    for i, ((x0, y0, x1, y1), centre) in enumerate(zip(windows, centres_ab_mm, strict=True)):
        if wall_ab_mm is None:
            a, b = rays.coordinate(0, y0, y1, x0, x1), rays.coordinate(1, y0, y1, x0, x1)
        else:
            a, b = wall_ab_mm[i]
        ca, cb = np.float32(centre[0]), np.float32(centre[1])
        plane, k = _band_hits(a, b, cos, sin, band_mm / 2, (float(ca), float(cb)))
        r, c = np.divmod(k, x1 - x0)
        # frame-flat pixel index: rows offset by y0, columns by x0
        flat = r * width
        flat += c + (y0 * width + x0)
        parts.append((a.reshape(-1).take(k) - ca, b.reshape(-1).take(k) - cb, plane + i * n_planes, flat))
    x, y, plane, flat = parts[0] if len(parts) == 1 else (np.concatenate(c) for c in zip(*parts, strict=True))
    near = np.flatnonzero(x * x + y * y <= reach * reach)
    plane, flat = plane.take(near), flat.take(near)
    cos_rows, sin_rows = np.tile(cos, len(parts)), np.tile(sin, len(parts))      # per (hold, plane) row
    along = cos_rows.take(plane) * x.take(near) + sin_rows.take(plane) * y.take(near)
    h, observed = rays.sample_flat(flat)
    return _profiles(plane, along, h, observed, n_planes * len(parts), n_half, bin_mm, smooth_mm, cover_mm)


def split_profiles(stacked: SectionProfiles, n_planes: int) -> list[SectionProfiles]:
    """The per-hold SectionProfiles of stacked_window_profiles (views, no copies)."""
    out = []
    for r in range(0, stacked.h_mean_mm.shape[0], n_planes):
        rows = slice(r, r + n_planes)
        out.append(SectionProfiles(stacked.u_mm, stacked.bin_mm, stacked.h_mean_mm[rows], stacked.count[rows],
                                   stacked.count_observed[rows], stacked.h_smooth_mm[rows],
                                   stacked.covered[rows]))
    return out
