"""The fast local wall and split give exactly the outputs of their plain versions.

local_wall.py and split.py were sped up (boxed reconstruction rounds, one-lookup watershed gaps,
histogram label boxes, fewer passes, the opening's square as sliding windows by doubling, the
nearest-cell upsampling of the labels as a column resize and repeated rows); the plain versions
they replaced are kept here as the oracle. Every array is compared bit for bit (floats as their
bit patterns), every region by contour, box, mask and area, on ClimbLab frames and on random
inputs with holes, NaN and inf.
"""

from __future__ import annotations

import warnings

import cv2
import numpy as np
import pytest

from suregrip.perception import local_wall as lw_mod
from suregrip.perception import split as split_mod
from suregrip.perception.handholds import DetectParams, analyse_frame
from suregrip.perception.local_wall import LocalWall, cell_px_for
from suregrip.perception.mask import Region, clean_binary_mask
from suregrip.sim.noise import D435iNoise
from tests.conftest import climblab

_FAR = np.float32(1e6)
_K3 = np.ones((3, 3), np.uint8)


# ---- the oracle: the plain versions --------------------------------------------------------------

def ref_opening(relief_coarse, seen, window_cells):
    k = max(int(window_cells) | 1, 3)
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    r = k // 2
    f0 = np.where(seen, relief_coarse, np.nan).astype(np.float32, copy=False)
    f = cv2.copyMakeBorder(f0, r, r, r, r, cv2.BORDER_REPLICATE)
    mirror = cv2.copyMakeBorder(f0, r, r, r, r, cv2.BORDER_REFLECT_101)
    f *= np.float32(2)
    f -= mirror
    f[r:-r, r:-r] = f0
    f[~np.isfinite(f)] = _FAR
    low = cv2.erode(f, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=float(_FAR))
    low[low >= _FAR / 2] = -_FAR
    wall = cv2.dilate(low, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=float(-_FAR))[r:-r, r:-r]
    return np.ascontiguousarray(wall)


def ref_smooth_seen(values, seen, k):
    if k <= 1:
        return values
    w = seen.astype(np.float32)
    num = cv2.blur(np.where(seen, values, 0).astype(np.float32), (k, k), borderType=cv2.BORDER_REFLECT)
    den = cv2.blur(w, (k, k), borderType=cv2.BORDER_REFLECT)
    return np.where(seen, num / np.maximum(den, 1e-6), np.nan).astype(np.float32)


def ref_estimate_local_wall(relief_mm, valid, cell_px, window_mm, cell_wall_mm, smooth_cells=3, wall_band_mm=3.0):
    coarse, seen = lw_mod.coarse_mean(relief_mm, valid, cell_px)   # unchanged: no oracle of its own
    window_cells = int(round(window_mm / max(cell_wall_mm, 1e-6)))
    base = ref_smooth_seen(coarse, seen, smooth_cells)
    wall_c = ref_opening(base, seen, window_cells)
    unknown = wall_c <= -_FAR / 2
    if unknown.any():
        wall_c[unknown] = float(np.nanmedian(coarse)) if seen.any() else 0.0
    resid = np.where(seen, coarse - wall_c, 0).astype(np.float32)
    on_wall = (seen & (resid < np.float32(wall_band_mm))).astype(np.float32)
    k = (max(window_cells // 2, 3) | 1,) * 2
    num = cv2.boxFilter(resid * on_wall, -1, k, borderType=cv2.BORDER_REFLECT)
    den = cv2.boxFilter(on_wall, -1, k, borderType=cv2.BORDER_REFLECT)
    wall_c += np.where(den > 1e-3, num / np.maximum(den, 1e-3), 0).astype(np.float32)
    if smooth_cells > 1:
        wall_c = cv2.blur(wall_c, (smooth_cells, smooth_cells), borderType=cv2.BORDER_REPLICATE)
    height, width = relief_mm.shape
    if cell_px == 1:
        wall = wall_c
    else:    # bilinear from the cell centres: the padded frame's integer-factor resize, cropped
        hc, wc = wall_c.shape
        wall = cv2.resize(wall_c, (wc * cell_px, hc * cell_px), interpolation=cv2.INTER_LINEAR)[:height, :width]
    rel_c = (coarse - wall_c).astype(np.float32)
    return LocalWall(cell_px, np.ascontiguousarray(wall, dtype=np.float32), rel_c, seen)


def ref_reconstruct(marker, mask, max_iter=500):
    rec = np.minimum(marker, mask).astype(np.float32)
    mask = mask.astype(np.float32, copy=False)
    prev = np.empty_like(rec)
    grown = np.empty_like(rec)
    for _ in range(0, max_iter, 4):
        np.copyto(prev, rec)
        for _ in range(4):
            cv2.dilate(rec, _K3, dst=grown)
            cv2.min(grown, mask, dst=rec)
        if cv2.norm(rec, prev, cv2.NORM_INF) == 0:
            break
    return rec


def ref_hold_markers(relief_mm, seen, dynamic_mm, cap_mm, min_height_mm, smooth_cells=3):
    f = np.where(seen, np.nan_to_num(relief_mm, nan=0.0), 0).astype(np.float32)
    f = np.maximum(f, 0)
    if smooth_cells > 1:
        f = cv2.blur(f, (smooth_cells, smooth_cells), borderType=cv2.BORDER_REPLICATE)
    low = np.float32(max(min_height_mm - dynamic_mm, 0.0))
    f[f <= low] = 0
    rec = ref_reconstruct(np.maximum(f - np.float32(dynamic_mm), 0), f)
    cap = min(cap_mm, dynamic_mm)
    top = ((f - rec) >= np.float32(dynamic_mm - cap)) & (f >= np.float32(min_height_mm))
    n, labels = cv2.connectedComponents(top.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    return n - 1, labels


def ref_watershed_labels(relief_mm, inside, markers, n_markers, scale_mm):
    rel = np.nan_to_num(relief_mm, nan=0.0)
    grey = np.clip(255.0 - rel / scale_mm, 0, 255).astype(np.uint8)
    img = cv2.merge([grey, grey, grey])
    seeds = markers.astype(np.int32) + 1
    seeds[markers == 0] = 0
    seeds[~inside & (markers == 0)] = 1
    cv2.watershed(img, seeds)
    lab = seeds - 1
    lab[lab < 0] = 0
    lab[~inside] = 0
    gaps = inside & (lab == 0)
    if gaps.any():
        labelled = lab > 0
        if not labelled.any():
            return lab
        src = cv2.compare(lab, 0, cv2.CMP_LE)
        _, nearest = cv2.distanceTransformWithLabels(src, cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL)
        table = np.concatenate(([0], lab[labelled])).astype(np.int32, copy=False)
        lab[gaps] = table[nearest[gaps]]
    return lab


def ref_label_boxes(labels, n):
    boxes = np.zeros((n + 1, 4), np.int64)
    lab = labels.astype(np.intp, copy=False)
    m = n + 1
    rows = np.bincount((np.arange(lab.shape[0], dtype=np.intp)[:, None] * m + lab).ravel(),
                       minlength=lab.shape[0] * m).reshape(lab.shape[0], m) > 0
    cols = np.bincount((lab + np.arange(lab.shape[1], dtype=np.intp)[None, :] * m).ravel(),
                       minlength=lab.shape[1] * m).reshape(lab.shape[1], m) > 0
    ids = np.flatnonzero(rows[:, 1:].any(axis=0)) + 1
    if ids.size == 0:
        return boxes
    r, c = rows[:, ids], cols[:, ids]
    boxes[ids, 0] = c.argmax(axis=0)
    boxes[ids, 1] = r.argmax(axis=0)
    boxes[ids, 2] = lab.shape[1] - c[::-1].argmax(axis=0)
    boxes[ids, 3] = lab.shape[0] - r[::-1].argmax(axis=0)
    return boxes


def ref_regions_from_labels(mask_u8, labels_coarse, n, min_area_px, cell_px):
    height, width = mask_u8.shape
    boxes = ref_label_boxes(labels_coarse, n).tolist()
    small = labels_coarse.astype(np.uint8) if n <= 255 else labels_coarse.astype(np.int32, copy=False)
    yy, xx = np.mgrid[0:height, 0:width]
    full = small[yy // cell_px, xx // cell_px]           # the cell each pixel lies in
    if small.dtype == np.uint8:
        on = cv2.bitwise_and(full, full, mask=mask_u8)
    else:
        on = full
        on[mask_u8 == 0] = 0
    out = []
    for k in range(1, n + 1):
        cx0, cy0, cx1, cy1 = boxes[k]
        if cx0 >= cx1:
            continue
        x0, x1 = cx0 * cell_px, min(cx1 * cell_px, width)
        y0, y1 = cy0 * cell_px, min(cy1 * cell_px, height)
        part = cv2.compare(on[y0:y1, x0:x1], k, cv2.CMP_EQ)
        contours, _ = cv2.findContours(part, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE, offset=(x0, y0))
        if not contours:
            continue
        c = contours[0] if len(contours) == 1 else max(contours, key=cv2.contourArea)
        bx, by, bw, bh = cv2.boundingRect(c)
        if bw * bh < min_area_px:
            continue
        local = np.zeros((bh, bw), np.uint8)
        cv2.drawContours(local, [c], -1, 1, thickness=cv2.FILLED, offset=(-bx, -by))
        area = cv2.countNonZero(local)
        if area < min_area_px:
            continue
        out.append(Region(c, (bx, by, bw, bh), local.view(bool), area))
    out.sort(key=lambda r: -r.area_px)
    return out


# ---- comparisons ---------------------------------------------------------------------------------

def same(a: np.ndarray, b: np.ndarray) -> bool:
    """Same dtype, shape and bits (float32 as uint32, so -0.0 != 0.0 and NaN payloads count)."""
    if a.dtype != b.dtype or a.shape != b.shape:
        return False
    if a.dtype == np.float32:
        return np.array_equal(a.view(np.uint32), b.view(np.uint32))
    if a.dtype == np.float64:
        return np.array_equal(a.view(np.uint64), b.view(np.uint64))
    return np.array_equal(a, b)


def same_wall(a: LocalWall, b: LocalWall) -> bool:
    return (a.cell_px == b.cell_px and same(a.wall_mm, b.wall_mm) and same(a.relief_coarse_mm, b.relief_coarse_mm)
            and same(a.seen_coarse, b.seen_coarse))


def same_regions(a: list[Region], b: list[Region]) -> bool:
    return len(a) == len(b) and all(
        x.box == y.box and x.area_px == y.area_px and same(x.contour, y.contour) and same(x.mask, y.mask)
        for x, y in zip(a, b, strict=True)
    )


def smooth_noise(rng, shape, scale) -> np.ndarray:
    k = int(rng.integers(1, 8)) * 2 + 1
    return (cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (k, k), 0) * scale).astype(np.float32)


# ---- ClimbLab frames -----------------------------------------------------------------------------

@pytest.mark.parametrize("scene", [("testfield", 450.0), ("testfield", 800.0), ("boulder", 450.0)])
def test_climblab_frames_match_the_plain_versions(scene, gripper):
    """As analyse_frame calls them (_local_mask, _local_regions), on the frames it sees."""
    rs = climblab(*scene)
    p = DetectParams()
    for seed in (0, 1, 2):
        raw = rs.frame(D435iNoise(), seed)
        g = analyse_frame(raw, rs.intr, p, gripper.reach_mm, rs.pose)
        assert g.wall == "local"
        d_w = g.wall_depth_mm
        valid = raw > 0
        z = raw.astype(np.float32)
        if rs.intr.depth_scale_mm != 1:
            z *= np.float32(rs.intr.depth_scale_mm)
        relief = np.subtract(np.float32(d_w), z)
        cell = cell_px_for(d_w, rs.intr.fx, p.local_cell_mm)
        args = (relief, valid, cell, p.local_window_mm, cell * d_w / rs.intr.fx)
        lw = lw_mod.estimate_local_wall(*args)
        assert same_wall(lw, ref_estimate_local_wall(*args))
        # analyse_frame takes the cell means of relief = d_w - z from those of z (0 where unmeasured)
        z_c, seen_z = lw_mod.coarse_mean(z, valid, cell, zero_where_invalid=True)
        from_z = (np.subtract(np.float32(d_w), z_c), seen_z)
        assert same(seen_z, lw.seen_coarse)
        np.testing.assert_allclose(from_z[0], lw_mod.coarse_mean(relief, valid, cell)[0], atol=2e-4)
        lw = lw_mod.estimate_local_wall(*args, coarse=from_z)
        assert same_wall(lw, g.local_wall)

        above = cv2.subtract(relief, lw.wall_mm)
        mask = cv2.compare(above, float(p.margin_mm), cv2.CMP_GT) & (valid.view(np.uint8) * np.uint8(255))
        mask = clean_binary_mask(mask, p.median_ksize, p.close_ksize)
        rel, seen = lw.relief_coarse_mm, lw.seen_coarse
        held = (p.split_dynamic_mm, p.split_cap_mm, p.min_height_mm)
        n, markers = split_mod.hold_markers(rel, seen, *held)
        n_ref, markers_ref = ref_hold_markers(rel, seen, *held)
        assert n == n_ref > 0 and same(markers, markers_ref)
        inside = (seen & (np.nan_to_num(rel, nan=0.0) > p.margin_mm)) | (markers > 0)
        labels = split_mod.watershed_labels(rel, inside, markers, n, scale_mm=0.25)
        assert same(labels, ref_watershed_labels(rel, inside, markers, n, scale_mm=0.25))
        assert same(split_mod._label_boxes(labels, n), ref_label_boxes(labels, n))
        regions = split_mod.regions_from_labels(mask, labels, n, p.min_area_px, cell)
        assert regions and same_regions(regions, ref_regions_from_labels(mask, labels, n, p.min_area_px, cell))


# ---- random inputs -------------------------------------------------------------------------------

def test_reconstruction_matches_on_random_domes_and_iteration_caps():
    rng = np.random.default_rng(1)
    for _ in range(150):
        shape = (int(rng.integers(1, 120)), int(rng.integers(1, 160)))
        mask = np.abs(smooth_noise(rng, shape, rng.choice([1, 10, 50])))
        if rng.random() < 0.3:
            mask[mask < np.quantile(mask, 0.4)] = 0
        marker = np.maximum(mask - rng.choice([0.5, 2, 5, 20]), 0).astype(np.float32)
        if rng.random() < 0.2:
            marker = (mask * rng.random(shape)).astype(np.float32)
        if rng.random() < 0.1:
            mask[rng.random(shape) < 0.02] = np.nan          # no order: the whole-image rounds
        max_iter = int(rng.choice([0, 1, 3, 4, 5, 9, 13, 500]))
        assert same(split_mod.reconstruct_by_dilation(marker, mask, max_iter), ref_reconstruct(marker, mask, max_iter))


def test_markers_and_watershed_match_with_holes_nan_and_inf():
    rng = np.random.default_rng(2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for _ in range(150):
            shape = (int(rng.integers(3, 150)), int(rng.integers(3, 200)))
            rel = smooth_noise(rng, shape, rng.choice([5, 15, 40]))
            seen = rng.random(shape) > rng.choice([0.0, 0.1, 0.5])
            rel[~seen] = np.nan
            for value in (np.inf, -np.inf, np.nan):
                if rng.random() < 0.2:
                    rel[rng.random(shape) < 0.01] = value
            if rng.random() < 0.15:
                rel = rel.astype(np.float64)
            held = (float(rng.choice([0, 2, 5, 8])), float(rng.choice([0, 1, 2, 10])), float(rng.choice([0, 4, 8, 20])),
                    int(rng.choice([1, 3, 5])))
            n, markers = split_mod.hold_markers(rel, seen, *held)
            n_ref, markers_ref = ref_hold_markers(rel, seen, *held)
            assert n == n_ref and same(markers, markers_ref)
            which = rng.random()
            inside = (np.ones(shape, bool) if which < 0.1 else np.zeros(shape, bool) if which < 0.2
                      else seen & (np.nan_to_num(rel, nan=0.0) > rng.choice([0.0, 2.0, 4.0])))
            if rng.random() < 0.8:
                inside |= markers > 0
            scale = float(rng.choice([0.25, 0.5, 3.0]))
            assert same(split_mod.watershed_labels(rel, inside, markers, n, scale),
                        ref_watershed_labels(rel, inside, markers, n, scale))


def test_label_boxes_and_regions_match_on_random_labels():
    rng = np.random.default_rng(3)
    for i in range(120):
        hc, wc = int(rng.integers(2, 300)), int(rng.integers(2, 330))     # past 256: banded histograms
        n = int(rng.choice([0, 1, 5, 40, 255, 256, 300]))                 # past 255: the bincount path
        coarse = rng.integers(0, n + 1, (max(hc // 8, 1), max(wc // 8, 1))).astype(np.int32)
        labels = cv2.resize(coarse, (wc, hc), interpolation=cv2.INTER_NEAREST) if rng.random() < 0.5 \
            else rng.integers(0, n + 1, (hc, wc)).astype(np.int32)
        assert same(split_mod._label_boxes(labels, n), ref_label_boxes(labels, n))
        if i < 50:
            cell = int(rng.integers(1, 4))
            shape = (int(rng.integers((hc - 1) * cell + 1, hc * cell + 1)),
                     int(rng.integers((wc - 1) * cell + 1, wc * cell + 1)))      # the ceil-sized grid's frames
            mask = cv2.morphologyEx((rng.random(shape) > 0.2).astype(np.uint8) * 255, cv2.MORPH_OPEN, _K3)
            min_area = int(rng.choice([0, 1, 50, 200, 2000]))
            assert same_regions(split_mod.regions_from_labels(mask, labels, n, min_area, cell),
                                ref_regions_from_labels(mask, labels, n, min_area, cell))


def test_local_wall_matches_on_random_relief_with_holes():
    rng = np.random.default_rng(4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for _ in range(60):
            shape = (int(rng.integers(8, 200)), int(rng.integers(8, 260)))
            relief = smooth_noise(rng, shape, rng.choice([5, 20, 60])) + rng.standard_normal(shape).astype(np.float32)
            valid = rng.random(shape) > rng.choice([0.0, 0.05, 0.3, 0.9])
            if rng.random() < 0.3:
                valid[: shape[0] // 2, : shape[1] // 3] = False     # windows without any data: the median
            if rng.random() < 0.3:
                relief[~valid] = np.nan
            args = (relief, valid, int(rng.choice([1, 2, 3, 4, 5, 7])), float(rng.choice([20.0, 60.0, 160.0])),
                    float(rng.choice([1.5, 3.0, 4.0])), int(rng.choice([1, 3, 5])))
            assert same_wall(lw_mod.estimate_local_wall(*args), ref_estimate_local_wall(*args))
            coarse, seen = lw_mod.coarse_mean(*args[:3])
            window = int(rng.choice([3, 7, 20]))
            opened = ref_opening(coarse, seen, window)
            opened[opened <= -_FAR / 2] = 1.5
            assert same(lw_mod.opening_wall(coarse, seen, window, 1.5), opened)
            for k in (1, 3, 5):
                assert same(lw_mod._smooth_seen(coarse, seen, k), ref_smooth_seen(coarse, seen, k))
            sample = coarse.ravel()[: int(rng.integers(1, coarse.size + 1))]
            if np.isfinite(sample).any():
                assert lw_mod._nanmedian(sample) == float(np.nanmedian(sample))


def test_opening_matches_with_exact_zeros_and_negative_zeros():
    """Sliding windows pick the same values as cv2's square; zeros (-0.0 takes cv2's own order)."""
    rng = np.random.default_rng(5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for i in range(400):
            shape = (int(rng.integers(1, 70)), int(rng.integers(1, 90)))
            f0 = (rng.standard_normal(shape) * rng.choice([0.5, 10])).astype(np.float32)
            if i % 2:
                f0 = np.round(f0).astype(np.float32)              # many exact zeros: flat walls
            if rng.random() < 0.25:
                f0[rng.random(shape) < 0.3] = -0.0
            if rng.random() < 0.5:
                f0[rng.random(shape) < rng.random()] = np.nan
            if rng.random() < 0.1:
                f0[rng.random(shape) < 0.05] = rng.choice([np.inf, -np.inf])
            window = int(rng.integers(0, 100))
            seen = np.ones(shape, bool)
            assert same(lw_mod._opening_nan(f0, window), ref_opening(f0, seen, window))


def test_cell_upsampling_and_block_means_are_the_plain_definitions():
    """upsample_cells: pixel (x, y) takes cell (x // c, y // c); coarse_mean: the mean of each block's
    valid pixels (edge blocks cut by the frame), seen where a twentieth of its pixels are valid, and
    the same with values already zero where invalid;
    cells_to_pixels_linear: a pixel at a cell's centre has that cell's value."""
    rng = np.random.default_rng(6)
    for _ in range(120):
        cell = int(rng.integers(1, 8))
        height, width = int(rng.integers(1, 120)), int(rng.integers(1, 150))
        hc, wc = -(-height // cell), -(-width // cell)
        small = rng.integers(0, 256, (hc, wc)).astype(np.uint8)
        yy, xx = np.mgrid[0:height, 0:width]
        full = split_mod.upsample_cells(small, cell, width, height)
        assert full.flags.c_contiguous and same(full, small[yy // cell, xx // cell])

        values = (rng.standard_normal((height, width)) * 20).astype(np.float32)
        valid = rng.random((height, width)) > rng.choice([0.0, 0.5, 0.97])
        mean, seen = lw_mod.coarse_mean(values, valid, cell)
        assert mean.shape == seen.shape == (hc, wc)
        for i, j in zip(rng.integers(0, hc, 6), rng.integers(0, wc, 6), strict=True):
            block = (slice(i * cell, (i + 1) * cell), slice(j * cell, (j + 1) * cell))
            ok = valid[block]
            assert seen[i, j] == (ok.mean() > 0.05 if cell > 1 else ok.any())
            if seen[i, j]:
                np.testing.assert_allclose(mean[i, j], values[block][ok].mean(), rtol=1e-5, atol=1e-4)
            else:
                assert np.isnan(mean[i, j])
        zeroed = np.where(valid, values, np.float32(0))
        mean_z, seen_z = lw_mod.coarse_mean(zeroed, valid, cell, zero_where_invalid=True)
        assert same(seen_z, seen) and same(mean_z, mean)
        if cell % 2:
            wall = lw_mod.cells_to_pixels_linear(np.nan_to_num(mean), cell, width, height)
            assert wall.shape == (height, width) and wall.flags.c_contiguous
            c = cell // 2
            centres = np.nan_to_num(mean)[: -(-(height - c) // cell), : -(-(width - c) // cell)]
            np.testing.assert_allclose(wall[c::cell, c::cell], centres, rtol=1e-6, atol=1e-4)
