"""Ray-cast a scene into a depth image from any camera pose (exact, before sensor errors).

Each pixel's ray is marched towards the wall with steps that cannot pass through the surface: the
ray descends g / (|d_z| + L |d_xy|) per step, g its height above the relief and L a bound on the
relief's gradient. Near the wall that converges geometrically, so a whole frame takes a few dozen
vectorised steps, not a loop over pixels.
"""

from __future__ import annotations

import numpy as np

from suregrip.geometry import CameraPose, Intrinsics
from suregrip.sim.scene import Scene


def pixel_rays(intr: Intrinsics, pose: CameraPose) -> np.ndarray:
    """World direction of every pixel's ray, scaled so one unit of t is one mm of camera depth."""
    v, u = np.mgrid[0 : intr.height, 0 : intr.width].astype(np.float64)
    d_cam = np.stack([(u - intr.ppx) / intr.fx, (v - intr.ppy) / intr.fy, np.ones_like(u)], -1)
    return d_cam @ pose.rotation.T


def render_depth_mm(scene: Scene, intr: Intrinsics, pose: CameraPose, tol_mm: float = 0.005,
                    max_steps: int = 400) -> np.ndarray:
    """Camera-frame depth z (mm) of the first surface along each pixel's ray; NaN where none."""
    d = pixel_rays(intr, pose).reshape(-1, 3)
    o = pose.position_mm
    lo, hi = scene.relief_range_mm()
    dz = d[:, 2]
    dxy = np.hypot(d[:, 0], d[:, 1])
    grad = scene.max_gradient()
    out = np.full(len(d), np.nan)
    toward = dz < -1e-9
    t = np.where(toward, (o[2] - hi - 0.5) / np.where(toward, -dz, 1.0), np.nan)
    t = np.maximum(t, 0.0)
    active = np.flatnonzero(toward)
    rate = -dz + grad * dxy
    for _ in range(max_steps):
        if active.size == 0:
            break
        ta = t[active]
        p = o + ta[:, None] * d[active]
        rel = scene.relief(p[:, 0], p[:, 1])
        gap = p[:, 2] - np.where(np.isnan(rel), lo - 1.0, rel)
        hit = gap <= tol_mm
        gone = np.isnan(rel) & (p[:, 2] < lo - 0.5)
        out[active[hit & ~np.isnan(rel)]] = ta[hit & ~np.isnan(rel)]
        step = np.maximum(gap, 0) / rate[active] + 1e-4
        t[active] = ta + step
        active = active[~(hit | gone)]
    return out.reshape(intr.height, intr.width)

