"""Scenes as heightfields over the wall plane (world x right, y up, relief z towards the robot).

Every primitive is a vectorised function relief(x, y) in mm. A scene is a base surface plus the
highest of its holds, so holds may touch and overlap as real holds do.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class TruncatedCone:
    """A truncated cone standing on the wall; incline_upper_deg makes the upper half steeper (or not).

    Both halves stand on the same base circle and rise to the same height, so the hold's footprint
    stays centred on its axis; a steeper half has a wider flat top. The halves blend over ±blend_deg
    about the horizontal so the surface stays continuous.
    """

    x_mm: float
    y_mm: float
    base_diameter_mm: float = 135.0
    height_mm: float = 61.0
    incline_deg: float = 60.0
    incline_upper_deg: float | None = None
    blend_deg: float = 8.0

    def __post_init__(self) -> None:
        worst = min(self.incline_deg, self.incline_upper_deg or self.incline_deg)
        if self.base_diameter_mm / 2 - self.height_mm / np.tan(np.deg2rad(worst)) < 0:
            raise ValueError("cone: base too narrow for its height and incline")

    @property
    def base_radius_mm(self) -> float:
        return self.base_diameter_mm / 2

    def incline_at(self, azimuth_deg: np.ndarray) -> np.ndarray:
        """Flank inclination along each azimuth (degrees counter-clockwise from wall +x)."""
        if self.incline_upper_deg is None:
            return np.full_like(np.asarray(azimuth_deg, float), self.incline_deg)
        s = np.sin(np.deg2rad(azimuth_deg))
        w = np.clip((s / np.sin(np.deg2rad(self.blend_deg)) + 1) / 2, 0, 1)
        return self.incline_deg + (self.incline_upper_deg - self.incline_deg) * w

    def relief(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        dx, dy = x - self.x_mm, y - self.y_mm
        r = np.hypot(dx, dy)
        t = np.tan(np.deg2rad(self.incline_at(np.rad2deg(np.arctan2(dy, dx)))))
        return np.clip((self.base_radius_mm - r) * t, 0, self.height_mm)

    @property
    def radius_mm(self) -> float:
        return self.base_radius_mm


@dataclass(frozen=True)
class SphericalCap:
    x_mm: float
    y_mm: float
    base_diameter_mm: float = 100.0
    height_mm: float = 40.0

    @property
    def sphere_radius_mm(self) -> float:
        a = self.base_diameter_mm / 2
        return (a * a + self.height_mm**2) / (2 * self.height_mm)

    def relief(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        rs = self.sphere_radius_mm
        r2 = (x - self.x_mm) ** 2 + (y - self.y_mm) ** 2
        return np.clip(np.sqrt(np.clip(rs * rs - r2, 0, None)) - (rs - self.height_mm), 0, None)

    @property
    def radius_mm(self) -> float:
        return self.base_diameter_mm / 2


@dataclass(frozen=True)
class Rock:
    """An irregular rock: a cap whose outline and crest wander with a few seeded harmonics."""

    x_mm: float
    y_mm: float
    base_diameter_mm: float = 110.0
    height_mm: float = 45.0
    roughness: float = 0.18
    seed: int = 0

    def _harmonics(self) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(self.seed)
        amp = rng.normal(0, self.roughness, 5) / np.arange(1, 6)
        phase = rng.uniform(0, 2 * np.pi, 5)
        return amp, phase

    def relief(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        amp, phase = self._harmonics()
        dx, dy = x - self.x_mm, y - self.y_mm
        psi = np.arctan2(dy, dx)
        k = np.arange(2, 7)
        wobble = 1 + np.sum(amp[:, None] * np.cos(np.multiply.outer(k, psi.ravel()) + phase[:, None]), axis=0)
        radius = self.base_diameter_mm / 2 * wobble.reshape(psi.shape)
        q = np.clip(1 - (np.hypot(dx, dy) / radius) ** 2, 0, None)
        return self.height_mm * q

    @property
    def radius_mm(self) -> float:
        amp, _ = self._harmonics()
        return self.base_diameter_mm / 2 * (1 + np.abs(amp).sum())


@dataclass(frozen=True)
class HeightfieldGrid:
    """A sampled relief (e.g. ClimbLab): z[i, j] at (x[j], y[i]), bilinear between, NaN = no surface."""

    x_mm: np.ndarray
    y_mm: np.ndarray
    z_mm: np.ndarray

    def relief(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        xs, ys = self.x_mm, self.y_mm
        fx = (x - xs[0]) / (xs[-1] - xs[0]) * (len(xs) - 1)
        fy = (y - ys[0]) / (ys[-1] - ys[0]) * (len(ys) - 1)
        inside = (fx >= 0) & (fx <= len(xs) - 1) & (fy >= 0) & (fy <= len(ys) - 1)
        i0 = np.clip(np.floor(fx).astype(np.int64), 0, len(xs) - 2)
        j0 = np.clip(np.floor(fy).astype(np.int64), 0, len(ys) - 2)
        tx, ty = np.clip(fx - i0, 0, 1), np.clip(fy - j0, 0, 1)
        z = self.z_mm
        top = z[j0, i0] * (1 - tx) + z[j0, i0 + 1] * tx
        bot = z[j0 + 1, i0] * (1 - tx) + z[j0 + 1, i0 + 1] * tx
        out = top * (1 - ty) + bot * ty
        return np.where(inside, out, np.nan)

    @property
    def extent_mm(self) -> tuple[float, float, float, float]:
        return (float(self.x_mm.min()), float(self.x_mm.max()), float(self.y_mm.min()), float(self.y_mm.max()))


Hold = TruncatedCone | SphericalCap | Rock


@dataclass(frozen=True)
class Scene:
    """A wall (flat, or a heightfield) with holds on it; NaN relief means nothing there to see."""

    holds: tuple[Hold, ...] = ()
    base: HeightfieldGrid | None = None
    name: str = "scene"
    meta: dict = field(default_factory=dict)

    def relief(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        out = self.base.relief(x, y) if self.base is not None else np.zeros(np.shape(x))
        if self.holds:
            extra = np.zeros(np.shape(x))
            for hold in self.holds:
                near = (np.abs(x - hold.x_mm) <= hold.radius_mm + 1) & (np.abs(y - hold.y_mm) <= hold.radius_mm + 1)
                if near.any():
                    extra[near] = np.maximum(extra[near], hold.relief(x[near], y[near]))
            out = out + extra
        return out

    def relief_range_mm(self) -> tuple[float, float]:
        if self.base is not None:
            lo, hi = float(np.nanmin(self.base.z_mm)), float(np.nanmax(self.base.z_mm))
        else:
            lo = hi = 0.0
        return lo, hi + max((h.height_mm for h in self.holds), default=0.0)

    def max_gradient(self) -> float:
        """A bound on |grad relief|, for safe ray stepping: sampled finely and padded by a fifth."""
        g = 0.0
        for hold in self.holds:
            r = hold.radius_mm + 2
            xs = np.arange(hold.x_mm - r, hold.x_mm + r, 0.25)
            ys = np.arange(hold.y_mm - r, hold.y_mm + r, 0.25)
            xx, yy = np.meshgrid(xs, ys)
            gy, gx = np.gradient(hold.relief(xx, yy), 0.25)
            g = max(g, float(np.nanmax(np.hypot(gx, gy))))
        if self.base is not None:
            z = self.base.z_mm
            gy, gx = np.gradient(z, np.abs(np.diff(self.base.y_mm)).mean(), np.abs(np.diff(self.base.x_mm)).mean())
            g += float(np.nanmax(np.hypot(gx, gy)))
        return 1.2 * g + 0.05
