"""Fill depth holes by linear interpolation between the nearest valid pixels (vectorised).

Holes are sparse (speckle, stereo shadows), so the work is done per hole, not per pixel: each
maximal run of listed holes in a row (or column) shares its two bounding pixels, found from the
sorted hole indices alone. The list need not hold every hole of the image: where a run's bounding
pixel is itself a hole that was not listed, the bound steps outward until it meets a measured
pixel, so the values are those of the whole-image fill whichever holes are asked for.
"""

from __future__ import annotations

import numpy as np


def _measured_at(depth_flat: np.ndarray, valid_flat: np.ndarray | None, idx: np.ndarray) -> np.ndarray:
    """Whether the pixels idx hold a measurement: valid_flat if given, else a positive finite depth."""
    if valid_flat is not None:
        return valid_flat.take(idx)
    d = depth_flat.take(idx)
    return d > 0 if d.dtype.kind in "iu" else np.isfinite(d) & (d > 0)


def _runs(pos: np.ndarray, line: np.ndarray, flat: np.ndarray, step: int) -> tuple[np.ndarray, ...]:
    """Runs of consecutive listed holes along lines: each hole's run, and per run the positions and
    flat indices of the pixels just before and just after it."""
    n = pos.size
    new = np.empty(n, bool)
    new[0] = True
    np.not_equal(pos[1:], pos[:-1] + 1, out=new[1:])
    new[1:] |= line[1:] != line[:-1]
    starts = np.flatnonzero(new)
    run = np.cumsum(new) - 1
    ends = np.empty_like(starts)
    ends[:-1] = starts[1:] - 1
    ends[-1] = n - 1
    return run, pos.take(starts) - 1, pos.take(ends) + 1, flat.take(starts) - step, flat.take(ends) + step


def _extend(depth_flat: np.ndarray, valid_flat: np.ndarray | None, bounds: list[tuple]) -> None:
    """Move run bounds outward (in place) past holes the list lacks, until a measured pixel.

    bounds: (positions, flat indices, flat step, position step, line length) per side; all sides
    are checked with one gather, and only runs that end on an unlisted hole take further steps.
    """
    pos_all = np.concatenate([b[0] for b in bounds])
    flat_all = np.concatenate([b[1] for b in bounds])
    length_all = np.concatenate([np.full(len(b[0]), b[4]) for b in bounds])
    need = np.flatnonzero((pos_all >= 0) & (pos_all < length_all))
    need = need[~_measured_at(depth_flat, valid_flat, flat_all.take(need))]
    if need.size == 0:
        return
    sizes = np.cumsum([0] + [len(b[0]) for b in bounds])
    for i, (pos, flat, step, pos_step, length) in enumerate(bounds):
        mine = need[(need >= sizes[i]) & (need < sizes[i + 1])] - sizes[i]
        while mine.size:
            pos[mine] += pos_step
            flat[mine] += step
            p = pos.take(mine)
            mine = mine[(p >= 0) & (p < length)]
            mine = mine[~_measured_at(depth_flat, valid_flat, flat.take(mine))]


def _values(depth_flat: np.ndarray, scale: np.float32, pos: np.ndarray, run: np.ndarray, p_pos: np.ndarray,
            n_pos: np.ndarray, p_flat: np.ndarray, n_flat: np.ndarray, length: int) -> np.ndarray:
    """Linear interpolation between each run's bounds; one-sided runs take the one neighbour,
    runs with none NaN. Everything but the last step is per run."""
    has_p, has_n = p_pos >= 0, n_pos < length
    zp = depth_flat.take(np.maximum(p_flat, 0)).astype(np.float32)
    zn = depth_flat.take(np.minimum(n_flat, depth_flat.size - 1)).astype(np.float32)
    if scale != 1:
        zp *= scale
        zn *= scale
    base = np.where(has_p, zp, zn)
    base[~(has_p | has_n)] = np.nan
    slope = np.where(has_p & has_n, (zn - zp) / np.maximum(n_pos - p_pos, 1), 0.0)
    return base.take(run) + slope.take(run) * (pos - p_pos.take(run))


def hole_fill_values(depth_flat: np.ndarray, holes: np.ndarray, shape: tuple[int, int],
                     scale: float = 1.0, valid_flat: np.ndarray | None = None,
                     complete: bool = False) -> np.ndarray:
    """fill_holes' value (float64, NaN if none) at the listed holes (flat indices, ascending).

    depth_flat: the flat image in any dtype, depth = depth_flat * scale in float32 (as the
    pipeline converts a frame); valid_flat: which pixels are measured (default: positive finite
    depth). The holes may be any subset of the image's holes; complete: they are all of them
    (which spares looking past unlisted ones). Rows and columns alike: a run is a stretch of
    consecutive listed holes on one line, bounded by the nearest measured pixels on either side.
    """
    h, w = shape
    rows, cols = np.divmod(holes, w)
    order = np.argsort(cols.astype(np.uint16) if w <= 65536 else cols, kind="stable")   # column-major
    holes_c, rows_c = holes.take(order), rows.take(order)
    run_r, pp_r, np_r, pf_r, nf_r = _runs(cols, rows, holes, 1)
    run_c, pp_c, np_c, pf_c, nf_c = _runs(rows_c, cols.take(order), holes_c, w)
    if not complete:
        _extend(depth_flat, valid_flat, [(pp_r, pf_r, -1, -1, w), (np_r, nf_r, 1, 1, w),
                                         (pp_c, pf_c, -w, -1, h), (np_c, nf_c, w, 1, h)])
    scale32 = np.float32(scale)
    by_row = _values(depth_flat, scale32, cols, run_r, pp_r, np_r, pf_r, nf_r, w)
    by_col = np.empty_like(by_row)
    by_col[order] = _values(depth_flat, scale32, rows_c, run_c, pp_c, np_c, pf_c, nf_c, h)
    return np.fmax(by_row, by_col)


def fill_holes_inplace(z_mm: np.ndarray, valid: np.ndarray | None = None,
                       holes: np.ndarray | None = None) -> np.ndarray:
    """fill_holes on a C-contiguous float32 image, writing into it; returns the flat hole indices.

    Give the valid mask, or the sorted flat indices of all the holes if already known (then a
    pixel counts as valid where its depth is positive and finite).
    """
    valid_flat = None if valid is None else np.asarray(valid, dtype=bool).reshape(-1)
    if holes is None:
        holes = np.flatnonzero(~valid_flat)
    if holes.size:
        z_flat = z_mm.reshape(-1)
        z_flat[holes] = hole_fill_values(z_flat, holes, z_mm.shape, 1.0, valid_flat, complete=True)
    return holes


def fill_holes(z_mm: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Interpolate along the row and along the column of each hole and keep the farther value.

    A stereo camera loses the wall in the shadow beside a protrusion; along a row that shadow
    would be bridged by a ramp from wall to hold, along a column by the wall itself. Keeping the
    farther value fills occlusion shadows with the background and leaves random speckle, where
    both agree, unchanged. Only the holes are computed; NaN where a hole has no valid pixel in its
    row or column.
    """
    z = np.array(z_mm, dtype=np.float32, order="C")
    fill_holes_inplace(z, np.asarray(valid, dtype=bool))
    return z
