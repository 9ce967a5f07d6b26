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


@lru_cache(maxsize=16)
def _corner_offsets(cos: tuple[float, ...], sin: tuple[float, ...], half_band_mm: float,
                    reach_mm: float) -> np.ndarray:
    """(P, 4, 2) float64 corners of each plane's band rectangle about its centre (fixed per gripper)."""
    c, s = np.asarray(cos, np.float64), np.asarray(sin, np.float64)
    d = np.stack([c, s], axis=-1)                 # along each line (P, 2)
    e = np.stack([-s, c], axis=-1)                # across it
    signs = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], np.float64)
    out = (signs[:, :1, None] * reach_mm * d[None] + signs[:, 1:, None] * half_band_mm * e[None]).transpose(1, 0, 2)
    out.flags.writeable = False
    return np.ascontiguousarray(out)


def _band_rects(rays: WallRays, windows: np.ndarray, centres: np.ndarray, cos: np.ndarray, sin: np.ndarray,
                half_band_mm: float, reach_mm: float) -> np.ndarray:
    """(n, P, 4) pixel rectangles x0, y0, x1, y1 (exclusive, inside each window) that hold every
    pixel of the window within half a band of section line p and within reach of the centre.

    Such a point lies in the rectangle |along| <= reach, |across| <= half band about the line;
    rays.pixel_boxes bounds its image over the depths of the window. Off a square wall: the windows.
    """
    z_range = np.array([cv2.minMaxLoc(rays.z_mm[y0:y1, x0:x1])[:2] for x0, y0, x1, y1 in windows.tolist()])
    offsets = _corner_offsets(tuple(cos.tolist()), tuple(sin.tolist()), float(half_band_mm), float(reach_mm))
    corners = centres.astype(np.float64)[:, None, None, :] + offsets                   # (n, P, 4, 2)
    boxes = rays.pixel_boxes(corners, z_range[:, 0], z_range[:, 1])
    if boxes is None:
        return np.repeat(windows[:, None, :], len(cos), axis=1)
    win = windows[:, None, :]
    return np.concatenate([np.maximum(win[..., :2], boxes[..., :2]), np.minimum(win[..., 2:], boxes[..., 2:])],
                          axis=-1)


def _band_hits(a: np.ndarray, b: np.ndarray, rects: np.ndarray, centres: np.ndarray, cos: np.ndarray,
               sin: np.ndarray, half_band_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """The frame-flat pixel index of every pixel of rectangle (i, p) within half a band of section
    line p through centre i, rectangle after rectangle (row i * P + p), row-major within each; and
    how many each rectangle holds.

    a, b: (H, W) wall coordinates of the frame. One fused multiply-add per rectangle
    (cv2.addWeighted, the centre folded into its offset); the flags of all rectangles go into one
    buffer so a single flatnonzero lists them.
    """
    width = a.shape[1]
    flat_rects = rects.reshape(-1, 4)
    w = np.maximum(flat_rects[:, 2] - flat_rects[:, 0], 0)
    h = np.maximum(flat_rects[:, 3] - flat_rects[:, 1], 0)
    sizes = w * h
    starts = np.zeros(len(sizes) + 1, np.int64)
    np.cumsum(sizes, out=starts[1:])
    within = np.empty(int(starts[-1]), bool)
    # per rectangle: the line's direction and the centre folded into addWeighted's offset (in
    # Python floats, which are the float64 arithmetic numpy would do, without a call per array)
    lines = [(c, s) for c, s in zip(cos.tolist(), sin.tolist(), strict=True)]
    weights = [(c, -s, -(c * cb - s * ca)) for ca, cb in centres.tolist() for c, s in lines]
    for (x0, y0, x1, y1), size, start, cw, (c, ms, off) in zip(
            flat_rects.tolist(), sizes.tolist(), starts[:-1].tolist(), w.tolist(), weights, strict=True):
        if size == 0:
            continue
        across = cv2.addWeighted(b[y0:y1, x0:x1], c, a[y0:y1, x0:x1], ms, off)
        np.abs(across, out=across)
        np.less_equal(across, half_band_mm, out=within[start : start + size].reshape(-1, cw))
    hits = np.flatnonzero(within)
    counts = np.diff(np.searchsorted(hits, starts))
    # per hit, its rectangle's numbers: runs of equal values, so np.repeat rather than a gather
    local = hits - np.repeat(starts[:-1], counts)
    # row within the rectangle: a float64 product by 1 / w floors exactly here (local < 2^31, w <= 2^16)
    r = ((local + 0.5) * np.repeat(1.0 / np.maximum(w, 1), counts)).astype(np.int64)
    # frame index = local + r * (width - w) + the rectangle's first pixel
    flat = local
    flat += r * np.repeat(width - w, counts)
    flat += np.repeat(flat_rects[:, 1] * width + flat_rects[:, 0], counts)
    return flat, counts


def _bin_stride(n_half: int) -> int:
    """Bins a plane takes in _profiles' layout: its 2 n_half + 1 and one spare."""
    return 2 * n_half + 2


def _profiles(row_base: np.ndarray, along: np.ndarray, h: np.ndarray, observed: np.ndarray, n_planes: int,
              n_half: int, bin_mm: float, smooth_mm: float, cover_mm: float,
              drop: np.ndarray | None = None) -> SectionProfiles:
    """Bin the section points and derive the smoothed, gap-filled profiles (any number of planes).

    row_base: per point, its plane's first bin plus n_half (plane * _bin_stride(n_half) + n_half),
    so that adding the point's bin offset from the centre gives its bin.

    The planes are processed end to end, each followed by one spare bin that is always an empty
    knot (NaN): one linear interpolation then bridges the gaps of every plane without ever bridging
    one plane into the next, with np.interp's arithmetic, as the per-plane calls it replaces.
    drop: points to leave out; they go to one more row after the planes, which is thrown away
    (cheaper than a compaction of every array).
    """
    n_bins = 2 * n_half + 1
    stride = _bin_stride(n_half)
    u_grid = _u_grid(n_half, bin_mm)
    q = np.divide(along, bin_mm)
    flat = np.rint(q, out=q).astype(np.int64)
    flat += row_base
    if drop is not None:
        np.copyto(flat, n_planes * stride, where=drop)
        n_planes += 1
    size = n_planes * stride
    count = np.bincount(flat, minlength=size).reshape(n_planes, stride)
    # weights as float64 up front: bincount's own conversion (of bool, float32) is the slower one
    count_obs = np.bincount(flat, weights=observed.astype(np.float64), minlength=size).reshape(n_planes, stride)
    sums = np.bincount(flat, weights=h.astype(np.float64), minlength=size).reshape(n_planes, stride)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.divide(sums, count, out=sums)               # NaN where empty (0 / 0), so in the spare bins
    keep = (slice(0, n_planes - (drop is not None)), slice(0, n_bins))
    mean_kept = mean[keep].copy()                             # the raw means; mean is gap-filled in place
    filled = mean
    have = count > 0
    have[:, n_bins] = True
    gaps = np.flatnonzero(~have)
    if gaps.size:
        filled.reshape(-1)[gaps] = _bridge(gaps, np.flatnonzero(have), filled.reshape(-1))
    lonely = np.count_nonzero(have, axis=1) < 3               # the spare bin and one more: no profile
    if lonely.any():
        filled[lonely] = np.nan
    smooth = _nan_box_mean(filled, int(round(smooth_mm / 2 / bin_mm)))
    covered = _dilate(count_obs > 0, int(np.ceil(cover_mm / bin_mm)))
    return SectionProfiles(u_grid, bin_mm, mean_kept, count[keep].copy(), count_obs[keep].copy(),
                           smooth[keep].copy(), covered[keep].copy())


def _bridge(gaps: np.ndarray, knots: np.ndarray, values: np.ndarray) -> np.ndarray:
    """np.interp(gaps, knots, values[knots], left=nan) for complementary sorted gaps and knots that
    end on a knot, with np.interp's arithmetic; no search: gap i has gaps[i] - i knots before it."""
    right = gaps - np.arange(gaps.size)                     # index in knots of the knot right of each gap
    x1 = knots.take(right)
    right -= 1
    x0 = knots.take(right)                                  # wraps at -1 before the first knot: set below
    y0, y1 = values.take(x0), values.take(x1)
    with np.errstate(invalid="ignore", over="ignore"):     # np.interp is silent about infinities too
        out = y1 - y0
        out /= x1 - x0
        slope = out.copy() if np.isinf(values).any() else None
        out *= gaps - x0
        out += y0
    if slope is not None:
        # as np.interp, where that is NaN try from the right knot, then flat: that can only give a
        # number next to an infinite knot
        bad = np.flatnonzero(np.isnan(out))
        with np.errstate(invalid="ignore", over="ignore"):
            alt = slope[bad] * (gaps[bad] - x1[bad]) + y1[bad]
        out[bad] = np.where(np.isnan(alt) & (y0[bad] == y1[bad]), y0[bad], alt)
    out[: int(np.searchsorted(right, 0))] = np.nan         # no knot to the left
    return out


def _nan_box_mean(values: np.ndarray, half_width: int) -> np.ndarray:
    """NaN-aware moving average along the last axis: the mean of the finite values within half_width
    bins, NaN where the value itself is NaN. Two cv2 running box sums (values, and how many)."""
    if half_width <= 0:
        return values
    ok = np.isfinite(values)
    k = (2 * half_width + 1, 1)
    zeroed = np.where(ok, values, 0.0)
    total = cv2.boxFilter(zeroed, -1, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
    # the counts are small integers: 16 bits hold them, and the division converts them exactly
    count = cv2.boxFilter(ok.view(np.uint8), cv2.CV_16U, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.divide(total, count, out=total)
    out += np.multiply(values, 0.0, out=zeroed)               # NaN where the input is NaN, else + 0
    return out


def stacked_window_profiles(rays: WallRays, windows: list[tuple[int, int, int, int]],
                            centres_ab_mm: list[np.ndarray], plane_angles_deg: np.ndarray,
                            half_length_mm: float, band_mm: float, bin_mm: float = 0.5,
                            smooth_mm: float = 3.0, cover_mm: float = 2.0) -> SectionProfiles:
    """Section profiles of several holds at once, straight from the hole-filled depth of the frame.

    Hold i owns rows i*P .. i*P + P - 1 (split_profiles cuts them apart). Per window only the band
    test touches every pixel (on the frame's wall coordinates rays.a_mm, rays.b_mm); everything
    after it (reach, relief, observed flag, binning) runs once for the few selected points of all
    holds together.
    """
    n_half = int(np.ceil(half_length_mm / bin_mm))
    reach = n_half * bin_mm + bin_mm / 2
    cos, sin = _unit_cached(tuple(np.asarray(plane_angles_deg, dtype=np.float64).tolist()))
    n_planes = len(cos)
    a_all, b_all = rays.a_mm, rays.b_mm
    centres = np.asarray(centres_ab_mm, dtype=np.float32).reshape(-1, 2)
    rects = _band_rects(rays, np.asarray(windows, dtype=np.int64).reshape(-1, 4), centres, cos, sin,
                        band_mm / 2, reach)
    flat, counts = _band_hits(a_all, b_all, rects, centres, cos, sin, band_mm / 2)
    n_rows = n_planes * len(windows)
    row_base = np.repeat(np.arange(n_rows) * _bin_stride(n_half) + n_half, counts)

    def per_point(per_row: np.ndarray) -> np.ndarray:
        return np.repeat(per_row, counts)

    x = a_all.reshape(-1).take(flat) - per_point(np.repeat(centres[:, 0], n_planes))
    y = b_all.reshape(-1).take(flat) - per_point(np.repeat(centres[:, 1], n_planes))
    n_holds = len(windows)
    along = (per_point(np.broadcast_to(cos, (n_holds, n_planes)).reshape(-1)) * x
             + per_point(np.broadcast_to(sin, (n_holds, n_planes)).reshape(-1)) * y)
    far = x * x + y * y > reach * reach
    h, observed = rays.sample_flat(flat)
    return _profiles(row_base, along, h, observed, n_rows, n_half, bin_mm, smooth_mm, cover_mm, far)


def split_profiles(stacked: SectionProfiles, n_planes: int) -> list[SectionProfiles]:
    """The per-hold SectionProfiles of stacked_window_profiles (views, no copies)."""
    out = []
    for r in range(0, stacked.h_mean_mm.shape[0], n_planes):
        rows = slice(r, r + n_planes)
        out.append(SectionProfiles(stacked.u_mm, stacked.bin_mm, stacked.h_mean_mm[rows], stacked.count[rows],
                                   stacked.count_observed[rows], stacked.h_smooth_mm[rows],
                                   stacked.covered[rows]))
    return out
