"""A heightfield wall rendered fast as aligned colour and depth: each pixel's ray marched with steps bounded by a
local Lipschitz map (a flat wall converges in two or three steps), relief and texture looked up with cv2.remap on
precomputed grids, warm-started from the previous frame."""

from __future__ import annotations

import cv2
import numpy as np

from suregrip.errors import InputError
from suregrip.geometry import CameraPose, Intrinsics
from suregrip.sim.scene import Scene
from suregrip.sim.texture import WallTexture

_MAP_COLS = 1024


class SurfaceRenderer:
    """Depth and colour of a heightfield wall with a world-fixed texture, from any camera pose.

    The relief (scene or grid) is resampled once onto a cell_mm grid covering `extent_mm`
    (x0, x1, y0, y1); that bilinear surface is the ground truth both images are rendered from.
    """

    def __init__(self, scene: Scene, extent_mm: tuple[float, float, float, float],
                 texture: WallTexture | None = None, intr: Intrinsics | None = None,
                 cell_mm: float = 0.5, lipschitz_radius_mm: float = 8.0) -> None:
        self.intr = intr or Intrinsics.d435i_640x480()
        self.texture = texture or WallTexture()
        self.cell_mm = float(cell_mm)
        x0, x1, y0, y1 = extent_mm
        self.x0_mm, self.y0_mm = float(x0), float(y0)
        nx = int(np.ceil((x1 - x0) / cell_mm)) + 1
        ny = int(np.ceil((y1 - y0) / cell_mm)) + 1
        yy, xx = np.mgrid[0:ny, 0:nx].astype(np.float64) * cell_mm
        relief = scene.relief(xx + x0, yy + y0)
        self.relief_mm = relief.astype(np.float32)
        self.hi_mm = float(np.nanmax(relief))
        self.lo_mm = float(np.nanmin(relief))
        self.start_margin_mm = 10.0
        # a bound on |grad| of the bilinear surface within lipschitz_radius_mm of every cell, and the
        # highest relief within max_radius_mm: both let a ray step down without passing the surface
        z = np.nan_to_num(self.relief_mm, nan=float(np.nanmin(relief)))
        self._zflat = np.pad(z.astype(np.float64), ((0, 1), (0, 1)), mode="edge").ravel()
        self._validflat = np.pad(np.isfinite(relief), ((0, 1), (0, 1))).ravel()
        gx = np.abs(np.diff(z, axis=1)) / cell_mm
        gy = np.abs(np.diff(z, axis=0)) / cell_mm
        gx = np.maximum(np.pad(gx, ((0, 0), (1, 0))), np.pad(gx, ((0, 0), (0, 1))))
        gy = np.maximum(np.pad(gy, ((1, 0), (0, 0))), np.pad(gy, ((0, 1), (0, 0))))
        grad = np.hypot(gx, gy).astype(np.float32)
        self.lip_radius_mm = float(lipschitz_radius_mm)
        self.max_radius_mm = 4.0 * self.lip_radius_mm
        self.lipschitz = cv2.dilate(grad, _disk(self.lip_radius_mm + cell_mm, cell_mm)) * 1.2 + 0.02
        self.max_relief = cv2.dilate(z.astype(np.float32), _disk(self.max_radius_mm + cell_mm, cell_mm)) + 0.05
        hgy, hgx = np.gradient(z, cell_mm)
        self._hgrad = np.dstack([self.relief_mm, hgx, hgy]).astype(np.float32)
        grey = self.texture.grey(self.x0_mm, self.y0_mm, nx, ny, cell_mm)
        self.atlas_bgr = np.ascontiguousarray(self.texture.bgr(grey, np.nan_to_num(relief)))
        v, u = np.mgrid[0:self.intr.height, 0:self.intr.width].astype(np.float64)
        self._rays_cam = np.stack([(u - self.intr.ppx) / self.intr.fx, (v - self.intr.ppy) / self.intr.fy,
                                   np.ones_like(u)], -1).reshape(-1, 3).astype(np.float32)

    def _lookup(self, image: np.ndarray, x_mm: np.ndarray, y_mm: np.ndarray, border: float) -> np.ndarray:
        """Bilinear samples of a grid image at world points, through cv2.remap (positions to 1/32 cell).

        remap wants a 2-D map under 32767 rows, hence the fold into rows of _MAP_COLS.
        """
        n = len(x_mm)
        rows = -(-n // _MAP_COLS)
        maps = np.full((2, rows * _MAP_COLS), -1e6, np.float32)
        maps[0, :n] = (x_mm - self.x0_mm) / self.cell_mm
        maps[1, :n] = (y_mm - self.y0_mm) / self.cell_mm
        out = cv2.remap(image, maps[0].reshape(rows, _MAP_COLS), maps[1].reshape(rows, _MAP_COLS),
                        cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=border)
        return out.reshape(rows * _MAP_COLS, *image.shape[2:])[:n]

    def _relief(self, x_mm: np.ndarray, y_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact bilinear relief and its gradient (d/dx, d/dy) at world points; NaN outside the grid."""
        fx = (x_mm - self.x0_mm) * (1.0 / self.cell_mm)
        fy = (y_mm - self.y0_mm) * (1.0 / self.cell_mm)
        ny, nx = self.relief_mm.shape
        inside = (fx >= 0) & (fx <= nx - 1) & (fy >= 0) & (fy <= ny - 1)
        i = np.clip(np.nan_to_num(fx), 0, nx - 1).astype(np.int64)
        j = np.clip(np.nan_to_num(fy), 0, ny - 1).astype(np.int64)
        tx, ty = fx - i, fy - j
        stride = nx + 1
        k = j * stride + i
        z = self._zflat
        z00, z01, z10, z11 = z.take(k), z.take(k + 1), z.take(k + stride), z.take(k + stride + 1)
        top = z00 + (z01 - z00) * tx
        bot = z10 + (z11 - z10) * tx
        rel = top + (bot - top) * ty
        gx = ((z01 - z00) * (1 - ty) + (z11 - z10) * ty) * (1.0 / self.cell_mm)
        gy = (bot - top) * (1.0 / self.cell_mm)
        inside &= self._validflat.take(k)
        return np.where(inside, rel, np.nan), gx, gy

    def _march(self, o: np.ndarray, d: np.ndarray, start_t: np.ndarray | None = None, tol_mm: float = 0.001,
               switch_mm: float = 0.5, max_steps: int = 40, overrelax: float = 1.8) -> np.ndarray:
        """Exact first hit (camera depth t, NaN if none) of rays o + t d, d scaled to unit camera z.

        Far from the surface a ray steps down by the larger of two safe steps (local Lipschitz bound;
        drop to the local maximum relief); within switch_mm it takes Newton steps on the exact bilinear
        surface, never back above the last point known to be outside. A ray is done when |gap| <= tol_mm
        or its Newton step is under tol_mm. start_t (per ray, NaN = none) must lie before the first hit.
        Over-relaxed far steps (x overrelax) can skip a sliver of
        surface at a silhouette; depth and colour still come from the same hit, so they stay aligned.
        """
        d = np.asarray(d, np.float64)
        t = np.full(len(d), np.nan)
        toward = np.flatnonzero(d[:, 2] < -1e-9)
        d = d[toward]
        dz = -d[:, 2]
        dxy = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
        ta = np.maximum((o[2] - self.hi_mm - 0.1) / dz, 0.0)
        if start_t is not None:
            ta = np.fmax(ta, np.asarray(start_t, np.float64)[toward])
        lo = ta.copy()  # largest t known to be outside the relief
        hi = np.full(len(d), np.inf)  # smallest t known to be inside it
        active = np.arange(len(d))
        last_gap = np.full(len(d), np.inf)
        for _ in range(max_steps):
            if active.size == 0:
                break
            da, tt = d[active], ta[active]
            px, py, pz = o[0] + tt * da[:, 0], o[1] + tt * da[:, 1], o[2] + tt * da[:, 2]
            rel, gx, gy = self._relief(px, py)
            gap = pz - rel
            last_gap[active] = gap
            gone = np.isnan(rel) & np.isinf(hi[active])
            gap = np.where(np.isnan(rel), -1.0, gap)  # off the grid after a bracketing step: inside
            lo[active] = np.where(gap > 0, np.maximum(lo[active], tt), lo[active])
            hi[active] = np.where(gap < 0, np.minimum(hi[active], tt), hi[active])
            new_t = tt.copy()
            # far and not yet bracketed: safe steps, over-relaxed (a step that lands inside brackets the hit)
            far = np.flatnonzero((gap > switch_mm) & ~gone & np.isinf(hi[active]))
            if far.size:
                fa = active[far]
                lip = self._lookup(self.lipschitz, px[far], py[far], 0.0)
                top = self._lookup(self.max_relief, px[far], py[far], 0.0)
                step_lip = np.minimum(gap[far] / (dz[fa] + lip * dxy[fa]), self.lip_radius_mm / dxy[fa])
                step_top = np.minimum((pz[far] - top) / dz[fa], self.max_radius_mm / dxy[fa])
                safe = np.maximum(np.maximum(step_lip, step_top), 1e-3)
                lo[fa] = tt[far] + safe
                floor_t = (o[2] - self.lo_mm) / dz[fa]  # never past the lowest relief: stays on the grid
                new_t[far] = np.maximum(np.minimum(tt[far] + overrelax * safe, floor_t), lo[fa])
            # near or bracketed: Newton, falling back to bisection when it leaves the bracket
            nr = np.flatnonzero(~((gap > switch_mm) & np.isinf(hi[active])) & ~gone)
            done_hit = np.zeros(active.size, bool)
            if nr.size:
                na = active[nr]
                f = gap[nr]
                df = da[nr, 2] - gx[nr] * da[nr, 0] - gy[nr] * da[nr, 1]
                with np.errstate(divide="ignore", invalid="ignore"):
                    cand = np.where(df < -1e-6, tt[nr] - f / df, np.nan)
                l, h = lo[na], hi[na]
                bracketed = np.isfinite(h)
                ok = (cand > l) & (cand < h)
                cand = np.where(ok, cand, np.where(bracketed, 0.5 * (l + h), l + np.maximum(f, 0) / dz[na]))
                at_surface = np.abs(f) <= tol_mm
                done_hit[nr] = at_surface | (np.abs(cand - tt[nr]) <= tol_mm)
                new_t[nr] = np.where(at_surface, tt[nr], cand)
            ta[active] = new_t
            t[toward[active[done_hit]]] = new_t[done_hit]
            active = active[~(done_hit | gone)]
        if active.size:  # slow grazing rays (a few hundred at silhouettes): the bracket, or the near point
            mid = np.where(np.isfinite(hi[active]), 0.5 * (lo[active] + hi[active]), ta[active])
            keep = np.isfinite(hi[active]) | (np.abs(last_gap[active]) <= switch_mm)
            t[toward[active[keep]]] = mid[keep]
        return t

    def render(self, pose: CameraPose, init_z_mm: np.ndarray | None = None,
               edge_px: int = 2) -> tuple[np.ndarray, np.ndarray]:
        """(z_mm float64 HxW, NaN where no surface; bgr float32 HxWx3, 0 there) seen from pose.

        Without init_z_mm every ray is marched (`_march`, ~0.4 s a frame). With the depth of a nearby
        pose (the previous frame), rays on smooth surface start there and take two Newton steps on
        the surface; rays within edge_px of a depth step in the old or new image, rays that did not
        converge and rays without a start are marched exactly. That assumes silhouettes move less
        than edge_px between the two poses (~0.2 px a frame for a 20 mm move in 5 s at 30 fps).
        """
        h, w = self.intr.height, self.intr.width
        d_all = self._rays_cam @ pose.rotation.T.astype(np.float32)
        o = pose.position_mm
        if init_z_mm is None:
            t = self._march(o, d_all)
        else:
            t = self._newton(o, d_all, np.asarray(init_z_mm, np.float64).reshape(-1), edge_px)
        tf = t.astype(np.float32)
        mx = (np.float32((o[0] - self.x0_mm) / self.cell_mm) + tf * (d_all[:, 0] / np.float32(self.cell_mm)))
        my = (np.float32((o[1] - self.y0_mm) / self.cell_mm) + tf * (d_all[:, 1] / np.float32(self.cell_mm)))
        bad = ~np.isfinite(tf)
        mx[bad] = -1e6
        my[bad] = -1e6
        bgr = cv2.remap(self.atlas_bgr, mx.reshape(h, w), my.reshape(h, w), cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
        return t.reshape(h, w), bgr

    def _edges(self, t: np.ndarray, edge_px: int) -> np.ndarray:
        """Pixels within edge_px of a depth step (> 4 mm across a 3x3 block) or of missing depth."""
        z = t.reshape(self.intr.height, self.intr.width).astype(np.float32)
        missing = ~np.isfinite(z)
        zf = np.where(missing, 0.0, z).astype(np.float32)
        k = np.ones((3, 3), np.uint8)
        step = (cv2.dilate(zf, k) - cv2.erode(np.where(missing, 1e9, z).astype(np.float32), k)) > 4.0
        mask = (step | missing).astype(np.uint8)
        return cv2.dilate(mask, np.ones((2 * edge_px + 1, 2 * edge_px + 1), np.uint8)).reshape(-1) > 0

    def _newton(self, o: np.ndarray, d: np.ndarray, t0: np.ndarray, edge_px: int,
                newton_steps: int = 2) -> np.ndarray:
        """Warm-started hits on smooth surface (two Newton steps: the start is within ~0.2 mm);
        everything doubtful goes to the exact marcher."""
        f32 = np.float32
        mx0, my0 = f32((o[0] - self.x0_mm) / self.cell_mm), f32((o[1] - self.y0_mm) / self.cell_mm)
        bx, by = (d[:, 0] / self.cell_mm).astype(f32), (d[:, 1] / self.cell_mm).astype(f32)
        dx, dy, dz = d[:, 0].astype(f32), d[:, 1].astype(f32), d[:, 2].astype(f32)
        t = np.nan_to_num(t0, nan=0.0).astype(f32)
        shape = (self.intr.height, self.intr.width)  # d is the whole image here
        f = df = None
        for _ in range(newton_steps):
            mx = (mx0 + t * bx).reshape(shape)
            my = (my0 + t * by).reshape(shape)
            hg = cv2.remap(self._hgrad, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                           borderValue=(np.nan, np.nan, np.nan)).reshape(-1, 3)
            f = f32(o[2]) + t * dz - hg[:, 0]
            df = dz - hg[:, 1] * dx - hg[:, 2] * dy
            with np.errstate(divide="ignore", invalid="ignore"):
                t = t - f / df
        good = (np.isfinite(t0) & np.isfinite(t) & (np.abs(f) < 0.01) & (df < -0.05)
                & ~self._edges(t0, edge_px))
        out = np.where(good, t.astype(np.float64), np.nan)
        # near depth steps: Newton from the pixel's own old depth and from the nearest and farthest old
        # depth around it (every surface the ray can now meet was seen there, silhouettes moving less
        # than edge_px); the smallest root wins. Rays where a nearer start failed to converge, or none
        # converged, are marched from in front of the nearest old depth.
        k = np.ones((2 * edge_px + 3, 2 * edge_px + 3), np.uint8)
        t0img = t0.astype(np.float32).reshape(shape)
        finite = np.isfinite(t0img)
        near_t = cv2.erode(np.where(finite, t0img, 1e9).astype(np.float32), k).reshape(-1).astype(np.float64)
        far_t = cv2.dilate(np.where(finite, t0img, -1e9).astype(np.float32), k).reshape(-1).astype(np.float64)
        redo = np.flatnonzero(~good)
        dr = d[redo].astype(np.float64)
        starts = np.stack([near_t[redo], t0[redo], far_t[redo]])
        starts[(starts > 1e8) | (starts < -1e8)] = np.nan
        roots = np.stack([self._newton_exact(o, dr, s0) for s0 in starts])
        best = np.nanmin(np.where(np.isfinite(roots), roots, np.inf), axis=0)
        failed_before = np.any(~np.isfinite(roots) & np.isfinite(starts) & (starts < best - 1.0), axis=0)
        sure = np.isfinite(best) & ~failed_before
        out[redo[sure]] = best[sure]
        rest = redo[~sure]
        start = np.where(near_t[rest] < 1e8, near_t[rest] - self.start_margin_mm, np.nan)
        out[rest] = self._march(o, d[rest], start)
        self.last_marched = len(rest)
        return out

    def _newton_exact(self, o: np.ndarray, d: np.ndarray, t: np.ndarray, steps: int = 5,
                      tol_mm: float = 0.001) -> np.ndarray:
        """Newton on the exact bilinear surface from t (NaN = no start); NaN where it did not converge."""
        t = t.copy()
        f = np.full(len(t), np.inf)
        for _ in range(steps):
            x, y, z = o[0] + t * d[:, 0], o[1] + t * d[:, 1], o[2] + t * d[:, 2]
            rel, gx, gy = self._relief(x, y)
            f = z - rel
            df = d[:, 2] - gx * d[:, 0] - gy * d[:, 1]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(np.abs(f) <= tol_mm, t, np.where(df < -1e-3, t - f / df, np.nan))
        return np.where((np.abs(f) <= 10 * tol_mm) & (t > 0), t, np.nan)


def _disk(radius_mm: float, cell_mm: float) -> np.ndarray:
    """A square covering the disk of radius_mm: conservative, and cv2 dilates by it separably (fast)."""
    k = 2 * int(np.ceil(radius_mm / cell_mm)) + 1
    return np.ones((k, k), np.uint8)


def wall_footprint_mm(intr: Intrinsics, poses: list[CameraPose], lo_mm: float, margin_mm: float) -> tuple:
    """World (x0, x1, y0, y1) that the image corners of every pose see on the plane z = lo_mm."""
    corners = np.array([[0, 0], [intr.width, 0], [0, intr.height], [intr.width, intr.height]], float)
    rays = np.column_stack([(corners[:, 0] - intr.ppx) / intr.fx, (corners[:, 1] - intr.ppy) / intr.fy,
                            np.ones(4)])
    pts = []
    for p in poses:
        d = rays @ p.rotation.T
        with np.errstate(divide="ignore"):
            t = np.where(d[:, 2] < 0, (lo_mm - p.position_mm[2]) / d[:, 2], np.nan)
        if np.isnan(t).any():
            raise InputError("vo sequence: the camera must face the wall (every image corner ray towards -z)")
        pts.append(p.position_mm[:2] + t[:, None] * d[:, :2])
    pts = np.concatenate(pts)
    return (pts[:, 0].min() - margin_mm, pts[:, 0].max() + margin_mm,
            pts[:, 1].min() - margin_mm, pts[:, 1].max() + margin_mm)
