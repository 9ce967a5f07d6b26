"""Where a handhold is: the centroid of its footprint on the wall.

Every pixel of the region is weighted by the wall area its surface patch covers, the Jacobian of
pixel -> wall coordinates. The paper's plain mean of points over-weights the flank facing the camera
(it fills more pixels), which pulls an off-axis hold towards the image centre; it stays as 'mean'.

The compiled kernels (footprint_centroids_ab, region_near, region_top, circle_centre_ab) each sit
beside a plain numpy twin of the same name ending in _numpy, which the tests hold them to.
"""

from __future__ import annotations

import cv2
import numpy as np
from numba import njit, uint64


@njit(cache=True, nogil=True, boundscheck=False)
def _difference(f: np.ndarray, y: int, x: int, along_x: bool) -> float:
    """Twice np.gradient of f at (y, x) along x or y: a central difference, one-sided (doubled) on the
    image's edges."""
    n = f.shape[1] if along_x else f.shape[0]
    i = x if along_x else y
    if n < 2:
        return 0.0
    lo, hi, k = i - 1, i + 1, 1.0
    if i == 0:
        lo, hi, k = 0, 1, 2.0
    elif i == n - 1:
        lo, hi, k = n - 2, n - 1, 2.0
    if along_x:
        return k * (np.float64(f[y, hi]) - np.float64(f[y, lo]))
    return k * (np.float64(f[hi, x]) - np.float64(f[lo, x]))


@njit(cache=True, nogil=True, boundscheck=False, fastmath={"reassoc", "contract"})
def _inner_row(a3: np.ndarray, b3: np.ndarray, mask: np.ndarray, x0: int, w: int) -> tuple[float, float, float]:
    """(area, area * a, area * b) summed over the masked pixels x0 .. x0 + w - 1 of an image row off
    the image's edges (central differences only); a3, b3: the rows of a and b above, at and below
    it, (3, W). Branch-free, unsigned indices and reorderable sums, so it runs in SIMD lanes
    (float32 products, float64 sums; the coordinates are finite)."""
    total, sum_a, sum_b = 0.0, 0.0, 0.0
    above, a, below = a3[0], a3[1], a3[2]
    above_b, b, below_b = b3[0], b3[1], b3[2]
    for c in range(w):
        x, left, right = uint64(x0 + c), uint64(x0 + c - 1), uint64(x0 + c + 1)
        a_u, a_v = a[right] - a[left], below[x] - above[x]
        b_u, b_v = b[right] - b[left], below_b[x] - above_b[x]
        area = abs(a_u * b_v - a_v * b_u) * np.float32(mask[uint64(c)])
        total += area
        sum_a += area * a[x]
        sum_b += area * b[x]
    return total, sum_a, sum_b


@njit(cache=True, nogil=True, boundscheck=False)
def footprint_centroids_ab(a_mm: np.ndarray, b_mm: np.ndarray, masks: np.ndarray, boxes: np.ndarray,
                           starts: np.ndarray) -> np.ndarray:
    """(n, 2) area-weighted centroids (a, b) of n regions; NaN where a region's area is zero.

    a_mm, b_mm: (H, W) wall coordinates of the frame, defined on each region and one pixel around it.
    Region i is the (h, w) bool mask masks[starts[i] : starts[i] + h * w] (row-major) at box
    x, y, w, h = boxes[i]. A pixel's weight is the wall area of its surface patch, |det| of
    np.gradient's Jacobian of pixel -> (a, b) (the factor four of the doubled differences cancels);
    one call for all regions of a frame, instead of gradient images of the frame and a weighted sum
    per region.
    """
    out = np.empty((boxes.shape[0], 2))
    height, width = a_mm.shape
    for i in range(boxes.shape[0]):
        x0, y0, w, h = boxes[i, 0], boxes[i, 1], boxes[i, 2], boxes[i, 3]
        o = starts[i]
        total, sum_a, sum_b = 0.0, 0.0, 0.0
        inner_x = x0 > 0 and x0 + w < width
        for r in range(h):
            y = y0 + r
            row = masks[o + r * w : o + (r + 1) * w]
            if inner_x and 0 < y < height - 1:
                t, sa, sb = _inner_row(a_mm[y - 1 : y + 2], b_mm[y - 1 : y + 2], row, x0, w)
                total += t
                sum_a += sa
                sum_b += sb
                continue
            for c in range(w):          # a row or column on the image's edge: one-sided differences there
                if not row[c]:
                    continue
                x = x0 + c
                a_u, a_v = _difference(a_mm, y, x, True), _difference(a_mm, y, x, False)
                b_u, b_v = _difference(b_mm, y, x, True), _difference(b_mm, y, x, False)
                area = abs(a_u * b_v - a_v * b_u)
                total += area
                sum_a += area * a_mm[y, x]
                sum_b += area * b_mm[y, x]
        out[i, 0] = sum_a / total if total > 0 else np.nan
        out[i, 1] = sum_b / total if total > 0 else np.nan
    return out


def _region_boxes(masks: np.ndarray, boxes: np.ndarray, starts: np.ndarray):
    """(x, y, w, h, inside) of each region of the kernels' packed layout (inside: its (h, w) bool mask)."""
    for (x, y, w, h), s in zip(boxes.tolist(), starts.tolist(), strict=True):
        yield x, y, w, h, masks[s : s + w * h].reshape(h, w).astype(bool, copy=False)


def footprint_centroids_ab_numpy(a_mm: np.ndarray, b_mm: np.ndarray, masks: np.ndarray, boxes: np.ndarray,
                                 starts: np.ndarray) -> np.ndarray:
    """footprint_centroids_ab in plain numpy: np.gradient's Jacobian over the frame in float64, then
    each region's area-weighted mean (the kernel sums float32 products: equal within ~1e-4 mm)."""
    a, b = a_mm.astype(np.float64), b_mm.astype(np.float64)
    a_v, a_u = np.gradient(a)
    b_v, b_u = np.gradient(b)
    area = np.abs(a_u * b_v - a_v * b_u)
    out = np.full((len(boxes), 2), np.nan)
    for i, (x, y, w, h, inside) in enumerate(_region_boxes(masks, boxes, starts)):
        weight = area[y : y + h, x : x + w] * inside
        total = weight.sum()
        if total > 0:
            out[i] = (weight * a[y : y + h, x : x + w]).sum() / total, (weight * b[y : y + h, x : x + w]).sum() / total
    return out


def mean_centroid_ab(a_mm: np.ndarray, b_mm: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """The paper's centroid: the plain mean of the region's points (wall coordinates as (h, w) arrays)."""
    return np.array([a_mm[inside].mean(), b_mm[inside].mean()])



@njit(cache=True, nogil=True, boundscheck=False)
def region_near(raw: np.ndarray, masks: np.ndarray, boxes: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Per region (masks, boxes, starts as in footprint_centroids_ab): the smallest measured raw depth
    count (> 0; NaN where the camera measured none of it)."""
    n = boxes.shape[0]
    near = np.full(n, np.nan)
    for i in range(n):
        x0, y0, w, h = boxes[i, 0], boxes[i, 1], boxes[i, 2], boxes[i, 3]
        o = starts[i]
        low = np.inf
        for r in range(h):
            y, row = uint64(y0 + r), o + r * w
            for c in range(w):          # unsigned indices and a select, no branch: the loop vectorises
                d = np.float64(raw[y, uint64(x0 + c)])
                low = min(low, d if masks[uint64(row + c)] & (d > 0) else np.inf)
        if low < np.inf:
            near[i] = low
    return near


@njit(cache=True, nogil=True, boundscheck=False)
def region_top(values: np.ndarray, masks: np.ndarray, boxes: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Per region the highest of `values` (-inf where there is none: NaN never counts)."""
    n = boxes.shape[0]
    top = np.full(n, -np.inf)
    for i in range(n):
        x0, y0, w, h = boxes[i, 0], boxes[i, 1], boxes[i, 2], boxes[i, 3]
        o = starts[i]
        high = np.float32(-np.inf)       # in the values' own type (float32 relief): more SIMD lanes
        for r in range(h):
            y, row = uint64(y0 + r), o + r * w
            for c in range(w):          # as region_near: a select (NaN != NaN never counts)
                v = values[y, uint64(x0 + c)]
                high = max(high, v if masks[uint64(row + c)] & (v == v) else np.float32(-np.inf))
        top[i] = high
    return top


def region_near_numpy(raw: np.ndarray, masks: np.ndarray, boxes: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """region_near in plain numpy: each region's smallest raw count > 0, NaN where it has none."""
    near = np.full(len(boxes), np.nan)
    for i, (x, y, w, h, inside) in enumerate(_region_boxes(masks, boxes, starts)):
        seen = raw[y : y + h, x : x + w][inside]
        seen = seen[seen > 0]
        if seen.size:
            near[i] = seen.min()
    return near


def region_top_numpy(values: np.ndarray, masks: np.ndarray, boxes: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """region_top in plain numpy: each region's largest value ignoring NaN, -inf where there is none."""
    top = np.full(len(boxes), -np.inf)
    for i, (x, y, w, h, inside) in enumerate(_region_boxes(masks, boxes, starts)):
        v = values[y : y + h, x : x + w][inside]
        v = v[~np.isnan(v)]
        if v.size:
            top[i] = v.max()
    return top


def seen_outline(mask: np.ndarray, observed: np.ndarray) -> tuple[np.ndarray, float]:
    """The part of a region's outline that borders wall the camera measured, and the share of the
    ring just outside the region that it did not measure.

    mask, observed: (h, w) bool of one region's box (one pixel of margin around the region). An
    outline pixel next to an unmeasured pixel (an occlusion shadow behind the hold, a stereo
    shadow) does not mark where the hold ends: the hold goes on, unseen. Returns a bool (h, w)
    image of the outline pixels whose 3 x 3 neighbourhood is all measured, and the unseen share.
    """
    m = mask.astype(np.uint8)
    kernel = np.ones((3, 3), np.uint8)
    ring = cv2.dilate(m, kernel).astype(bool) & ~mask
    unseen = ring & ~observed
    n_ring = int(np.count_nonzero(ring))
    edge = mask & ~cv2.erode(m, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    near_unseen = cv2.dilate((~observed).astype(np.uint8), kernel).astype(bool)
    share = float(np.count_nonzero(unseen)) / n_ring if n_ring else 0.0
    return edge & ~near_unseen, share


def _kasa(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float] | None:
    """Kåsa's linear least-squares circle (centre, radius) of centred points; None if degenerate."""
    # the normal equations of [x y 1] sol = x^2 + y^2: a 3 x 3 system whatever the number of points
    r2 = x * x + y * y
    sx, sy, sxx, syy, sxy = x.sum(), y.sum(), x @ x, y @ y, x @ y
    normal = np.array([[sxx, sxy, sx], [sxy, syy, sy], [sx, sy, float(x.size)]])
    sol, _, rank, _ = np.linalg.lstsq(normal, np.array([x @ r2, y @ r2, r2.sum()]), rcond=None)
    if rank < 3:
        return None
    ca, cb = sol[0] / 2, sol[1] / 2
    return ca, cb, float(np.sqrt(max(sol[2] + ca * ca + cb * cb, 0.0)))


def circle_centre_ab_numpy(a_mm: np.ndarray, b_mm: np.ndarray, inlier_mm: float = 2.0,
                           rounds: int = 3) -> np.ndarray | None:
    """Centre of the circle through the points (Kåsa's linear fit, refitted on the points within
    inlier_mm of the last circle), or None when the points are too few or collinear.

    A footprint's seen arc fixes its centre where the area centroid, missing the hidden side, is
    pulled towards the camera. On a half arc a few stray points (a top's rim next to a thin
    shadow) move a plain fit by millimetres, hence the refits.
    """
    a = np.asarray(a_mm, np.float64).ravel()
    b = np.asarray(b_mm, np.float64).ravel()
    if a.size < 12:
        return None
    a0, b0 = a.mean(), b.mean()
    x, y = a - a0, b - b0
    keep = np.ones(x.size, bool)
    fit = None
    for _ in range(rounds):
        fit = _kasa(x[keep], y[keep])
        if fit is None:
            return None
        ca, cb, r = fit
        inside = np.abs(np.hypot(x - ca, y - cb) - r) <= inlier_mm
        if np.count_nonzero(inside) < 12 or (inside == keep).all():
            break
        keep = inside
    return np.array([a0 + fit[0], b0 + fit[1]])


@njit(cache=True, nogil=True)
def _kasa_solve(x: np.ndarray, y: np.ndarray, keep: np.ndarray) -> tuple[bool, float, float, float]:
    """_kasa on the kept points: the 3 x 3 normal equations by Cramer's rule; False when they are
    singular to rounding (|det| against Hadamard's bound, the product of the diagonal)."""
    sx = sy = sxx = syy = sxy = sxr = syr = sr = 0.0
    n = 0
    for i in range(x.size):
        if keep[i]:
            xi, yi = x[i], y[i]
            r2 = xi * xi + yi * yi
            sx += xi
            sy += yi
            sxx += xi * xi
            syy += yi * yi
            sxy += xi * yi
            sxr += xi * r2
            syr += yi * r2
            sr += r2
            n += 1
    m00, m01, m02, m11, m12, m22 = sxx, sxy, sx, syy, sy, float(n)
    c00 = m11 * m22 - m12 * m12
    c01 = m02 * m12 - m01 * m22
    c02 = m01 * m12 - m02 * m11
    det = m00 * c00 + m01 * c01 + m02 * c02
    if not abs(det) > 1e-12 * m00 * m11 * m22:
        return False, 0.0, 0.0, 0.0
    c11 = m00 * m22 - m02 * m02
    c12 = m01 * m02 - m00 * m12
    c22 = m00 * m11 - m01 * m01
    s0 = (c00 * sxr + c01 * syr + c02 * sr) / det      # the symmetric matrix's inverse is its cofactors / det
    s1 = (c01 * sxr + c11 * syr + c12 * sr) / det
    s2 = (c02 * sxr + c12 * syr + c22 * sr) / det
    ca, cb = s0 / 2, s1 / 2
    return True, ca, cb, np.sqrt(max(s2 + ca * ca + cb * cb, 0.0))


@njit(cache=True, nogil=True)
def _circle_centre(a: np.ndarray, b: np.ndarray, inlier_mm: float, rounds: int) -> tuple[bool, float, float]:
    """circle_centre_ab_numpy's refits, compiled: (found, centre a, centre b)."""
    n = a.size
    if n < 12:
        return False, 0.0, 0.0
    a0, b0 = a.mean(), b.mean()
    x, y = a - a0, b - b0
    keep = np.ones(n, np.bool_)
    inside = np.empty(n, np.bool_)
    ca = cb = 0.0
    for _ in range(rounds):
        ok, ca, cb, r = _kasa_solve(x, y, keep)
        if not ok:
            return False, 0.0, 0.0
        count, same = 0, True
        for i in range(n):
            inside[i] = abs(np.hypot(x[i] - ca, y[i] - cb) - r) <= inlier_mm
            count += inside[i]
            same = same and inside[i] == keep[i]
        if count < 12 or same:
            break
        keep[:] = inside
    return True, a0 + ca, b0 + cb


def circle_centre_ab(a_mm: np.ndarray, b_mm: np.ndarray, inlier_mm: float = 2.0,
                     rounds: int = 3) -> np.ndarray | None:
    """circle_centre_ab_numpy compiled (one call instead of a dozen small numpy ones per refit)."""
    a = np.ascontiguousarray(a_mm, np.float64).ravel()
    b = np.ascontiguousarray(b_mm, np.float64).ravel()
    ok, ca, cb = _circle_centre(a, b, float(inlier_mm), int(rounds))
    return np.array([ca, cb]) if ok else None
