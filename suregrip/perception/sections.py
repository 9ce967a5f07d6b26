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

from suregrip.perception.band_bins import Bands, Bins, bin_bands, finish_profiles

if TYPE_CHECKING:
    from suregrip.perception.wall_rays import WallRays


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


@dataclass(frozen=True)
class SectionSpec:
    """How a frame's sections are cut: the gripper's plane angles, how far along each plane from the
    centre, and the band, bin, smoothing and coverage widths (all in the wall, mm)."""

    plane_angles_deg: tuple[float, ...]
    half_length_mm: float
    band_mm: float
    bin_mm: float = 0.5
    smooth_mm: float = 3.0
    cover_mm: float = 2.0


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


def band_rects(rays: WallRays, windows: np.ndarray, centres: np.ndarray, cos: np.ndarray, sin: np.ndarray,
               half_band_mm: float, reach_mm: float) -> np.ndarray:
    """(n, P, 4) pixel rectangles x0, y0, x1, y1 (exclusive, inside each window) that hold every
    pixel of the window within half a band of section line p and within reach of the centre.

    Such a point lies in the rectangle |along| <= reach, |across| <= half band about the line;
    rays.pixel_boxes bounds its image over the depths of the window. Off a square wall: the windows.
    """
    z_range = np.array([cv2.minMaxLoc(rays.z_mm[y0:y1, x0:x1])[:2] for x0, y0, x1, y1 in windows.tolist()],
                       np.float64).reshape(-1, 2)
    offsets = _corner_offsets(tuple(cos.tolist()), tuple(sin.tolist()), float(half_band_mm), float(reach_mm))
    corners = centres.astype(np.float64)[:, None, None, :] + offsets                   # (n, P, 4, 2)
    boxes = rays.pixel_boxes(corners, z_range[:, 0], z_range[:, 1])
    if boxes is None:
        return np.repeat(windows[:, None, :], len(cos), axis=1), z_range
    win = windows[:, None, :]
    return np.concatenate([np.maximum(win[..., :2], boxes[..., :2]), np.minimum(win[..., 2:], boxes[..., 2:])],
                          axis=-1), z_range


def _bin_stride(n_half: int) -> int:
    """Bins a plane takes in _profiles' layout: its 2 n_half + 1 and one spare."""
    return 2 * n_half + 2


def _profiles(count: np.ndarray, count_obs: np.ndarray, sums: np.ndarray, n_planes: int, n_half: int,
              bin_mm: float, smooth_mm: float, cover_mm: float) -> SectionProfiles:
    """The smoothed, gap-filled profiles of binned section points (any number of planes).

    count, count_obs, sums: (n_planes * _bin_stride(n_half),) per bin the points, the measured
    points and their summed relief, plane after plane (band_bins.finish_profiles says what each
    profile holds).
    """
    n_bins = 2 * n_half + 1
    stride = _bin_stride(n_half)
    mean, smooth, covered = finish_profiles(count, sums, count_obs, n_planes, n_bins, stride,
                                            int(round(smooth_mm / 2 / bin_mm)), int(np.ceil(cover_mm / bin_mm)))
    kept = (slice(None), slice(0, n_bins))
    return SectionProfiles(_u_grid(n_half, bin_mm), bin_mm, mean, count.reshape(n_planes, stride)[kept].copy(),
                           count_obs.reshape(n_planes, stride)[kept].copy(), smooth, covered)


def stacked_window_profiles(rays: WallRays, windows: list[tuple[int, int, int, int]],
                            centres_ab_mm: list[np.ndarray], spec: SectionSpec) -> SectionProfiles:
    """Section profiles of several holds at once, straight from the hole-filled depth of the frame.

    Hold i owns rows i*P .. i*P + P - 1 (split_profiles cuts them apart). The band test, binning and
    smoothing of all holds are compiled loops (band_bins.py) on the frame's wall coordinates
    rays.a_mm, rays.b_mm, reading only the pixels near each band.
    """
    bin_mm, band_mm = spec.bin_mm, spec.band_mm
    n_half = int(np.ceil(spec.half_length_mm / bin_mm))
    reach = n_half * bin_mm + bin_mm / 2
    cos, sin = _unit_cached(tuple(float(a) for a in spec.plane_angles_deg))
    n_planes = len(cos)
    centres = np.asarray(centres_ab_mm, dtype=np.float32).reshape(-1, 2)
    rects, z_range = band_rects(rays, np.asarray(windows, dtype=np.int64).reshape(-1, 4), centres, cos, sin,
                                band_mm / 2, reach)
    n_rows = n_planes * len(windows)
    stride = _bin_stride(n_half)
    bins = Bins(np.zeros(n_rows * stride, np.int64), np.zeros(n_rows * stride), np.zeros(n_rows * stride))
    bands = Bands(rects.reshape(-1, 4), z_range, centres, cos, sin, np.float32(band_mm / 2), reach,
                  np.float32(bin_mm), n_half, stride)
    bin_bands(rays.band_points(), bands, rays.row_cuts(), bins)
    count, count_obs, sums = bins
    return _profiles(count, count_obs, sums, n_rows, n_half, bin_mm, spec.smooth_mm, spec.cover_mm)


def split_profiles(stacked: SectionProfiles, n_planes: int) -> list[SectionProfiles]:
    """The per-hold SectionProfiles of stacked_window_profiles (views, no copies)."""
    out = []
    for r in range(0, stacked.h_mean_mm.shape[0], n_planes):
        rows = slice(r, r + n_planes)
        out.append(SectionProfiles(stacked.u_mm, stacked.bin_mm, stacked.h_mean_mm[rows], stacked.count[rows],
                                   stacked.count_observed[rows], stacked.h_smooth_mm[rows],
                                   stacked.covered[rows]))
    return out
