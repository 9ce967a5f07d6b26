"""A texture fixed to the wall: multi-scale value noise hashed from world (x, y), the same from any pose.

The relief is a heightfield, so world (x, y) names one surface point; hashing the lattice from
integer world coordinates makes the pattern independent of which patch of wall is sampled.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

#: lattice spacings (mm) of the octaves: 2 mm is about three pixels at 300 mm, so nothing aliases
DEFAULT_CELLS_MM = (2.0, 4.0, 8.0, 16.0, 32.0)


def lattice_hash(i: np.ndarray, j: np.ndarray, salt: int) -> np.ndarray:
    """Uniform [0, 1) values from integer lattice coordinates (a 32-bit integer mix, vectorised)."""
    with np.errstate(over="ignore"):
        h = (np.asarray(i, np.int64).astype(np.uint32) * np.uint32(0x8DA6B343)
             ^ np.asarray(j, np.int64).astype(np.uint32) * np.uint32(0xD8163841)
             ^ np.uint32((salt * 0x9E3779B1) & 0xFFFFFFFF))
        h ^= h >> np.uint32(16)
        h *= np.uint32(0x7FEB352D)
        h ^= h >> np.uint32(15)
        h *= np.uint32(0x846CA68B)
        h ^= h >> np.uint32(16)
    return h.astype(np.float64) / 2.0**32


@dataclass(frozen=True)
class WallTexture:
    """Grey-level value noise (octaves of bicubic-interpolated hashed lattices) plus hold tinting.

    amplitude of an octave ∝ cell^persistence_exp: real rock has more energy at coarse scales.
    `blank=True` gives a uniform grey wall (no texture at all), for the failure tests.
    """

    seed: int = 0
    cells_mm: tuple[float, ...] = DEFAULT_CELLS_MM
    persistence_exp: float = 0.5
    mean: float = 128.0
    contrast: float = 70.0
    wall_bgr: tuple[float, float, float] = (0.85, 0.95, 1.0)
    hold_bgr: tuple[float, float, float] = (0.35, 0.65, 1.0)
    blank: bool = False

    def grey(self, x0_mm: float, y0_mm: float, width: int, height: int, texel_mm: float) -> np.ndarray:
        """float32 grey image of the texture on a grid: pixel [r, c] is at (x0 + c*texel, y0 + r*texel)."""
        out = np.zeros((height, width), np.float32)
        if self.blank:
            return out + np.float32(self.mean)
        total = 0.0
        for k, cell in enumerate(self.cells_mm):
            i0 = int(np.floor(x0_mm / cell)) - 2
            j0 = int(np.floor(y0_mm / cell)) - 2
            ni = int(np.ceil(width * texel_mm / cell)) + 5
            nj = int(np.ceil(height * texel_mm / cell)) + 5
            jj, ii = np.mgrid[j0:j0 + nj, i0:i0 + ni]
            lattice = (lattice_hash(ii, jj, self.seed * 131 + k) - 0.5).astype(np.float32)
            cols = (x0_mm + np.arange(width) * texel_mm) / cell - i0
            rows = (y0_mm + np.arange(height) * texel_mm) / cell - j0
            map_x = np.broadcast_to(cols.astype(np.float32)[None, :], (height, width))
            map_y = np.broadcast_to(rows.astype(np.float32)[:, None], (height, width))
            amp = cell ** self.persistence_exp
            out += amp * cv2.remap(lattice, np.ascontiguousarray(map_x), np.ascontiguousarray(map_y),
                                   cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE)
            total += amp * amp
        # value noise of unit-variance lattices has std ~0.29 per octave; normalise the sum to ~1
        out *= np.float32(1.0 / (0.29 * np.sqrt(total)))
        return np.clip(self.mean + self.contrast * out, 0, 255).astype(np.float32)

    def bgr(self, grey: np.ndarray, relief_mm: np.ndarray) -> np.ndarray:
        """float32 BGR atlas: the grey pattern tinted as wall, or as a plastic hold where relief > 1 mm
        (no tint either when blank: nothing at all to track)."""
        on_hold = np.clip(relief_mm - 0.5, 0.0, 1.0).astype(np.float32)[..., None]
        if self.blank:
            on_hold = np.zeros_like(on_hold)
        wall = np.asarray(self.wall_bgr, np.float32)
        hold = np.asarray(self.hold_bgr, np.float32)
        tint = wall * (1 - on_hold) + hold * on_hold
        return grey[..., None] * tint
