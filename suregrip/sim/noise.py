"""Sensor errors of an Intel RealSense D435i: depth noise, quantisation, stereo shadows, dropouts."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suregrip.geometry import Intrinsics


@dataclass(frozen=True)
class D435iNoise:
    """RMS = z^2 * subpixel / (f * B) (Intel's tuning guide), B = 50 mm, subpixel 0.08."""

    subpixel: float = 0.08
    baseline_mm: float = 50.0
    speckle_fraction: float = 0.01
    occlusion: bool = True
    min_z_mm: float = 280.0
    max_z_mm: float = 10000.0

    def rms_mm(self, z_mm: np.ndarray, fx: float) -> np.ndarray:
        return z_mm * z_mm * self.subpixel / (fx * self.baseline_mm)


def stereo_shadow(z_mm: np.ndarray, intr: Intrinsics, baseline_mm: float) -> np.ndarray:
    """Pixels the right imager (baseline_mm to camera +x) cannot see: the band left of a protrusion.

    In the rectified pair a point at column u appears at u - f B / z on the right; a pixel is
    hidden when some pixel further right lands at or left of it there (it is closer and in front).
    """
    u = np.arange(intr.width, dtype=np.float64)[None, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        ur = np.where(np.isfinite(z_mm) & (z_mm > 0), u - intr.fx * baseline_mm / z_mm, np.inf)
    right_min = np.minimum.accumulate(ur[:, ::-1], axis=1)[:, ::-1]
    ahead = np.concatenate([right_min[:, 1:], np.full((ur.shape[0], 1), np.inf)], axis=1)
    return ahead < ur - 0.5


def to_z16(z_mm: np.ndarray, intr: Intrinsics, noise: D435iNoise | None = None,
           seed: int | None = None) -> np.ndarray:
    """Quantise to depth units; with noise, add the D435i errors first (0 = no depth, as z16)."""
    z = np.array(z_mm, dtype=np.float64)
    missing = ~np.isfinite(z)
    if noise is not None:
        rng = np.random.default_rng(seed)
        ok = ~missing
        z[ok] += rng.normal(0.0, 1.0, ok.sum()) * noise.rms_mm(z[ok], intr.fx)
        if noise.occlusion:
            missing |= stereo_shadow(np.where(missing, np.nan, z_mm), intr, noise.baseline_mm)
        missing |= rng.random(z.shape) < noise.speckle_fraction
        missing |= (z < noise.min_z_mm) | (z > noise.max_z_mm)
    counts = np.rint(np.where(missing, 0, z) / intr.depth_scale_mm)
    return np.clip(counts, 0, 65535).astype(np.uint16)
