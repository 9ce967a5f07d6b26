"""Fill depth holes by linear interpolation between the nearest valid pixels (vectorised).

Holes are sparse (speckle, stereo shadows), so the work is done per hole, not per pixel: each
maximal run of listed holes in a row (or column) shares its two bounding pixels, found from the
sorted hole indices alone. The list need not hold every hole of the image: where a run's bounding
pixel is itself a hole that was not listed, the bound jumps outward to the nearest measured
pixel, so the values are those of the whole-image fill whichever holes are asked for.
"""

from __future__ import annotations

import numpy as np


def _measured(d: np.ndarray) -> np.ndarray:
    """Which depths are measurements: positive, and finite for float images."""
    return d > 0 if d.dtype.kind in "iu" else np.isfinite(d) & (d > 0)


def _measured_at(depth_flat: np.ndarray, valid_flat: np.ndarray | None, idx: np.ndarray) -> np.ndarray:
    """Whether the pixels idx hold a measurement: valid_flat if given, else a positive finite depth."""
    return valid_flat.take(idx) if valid_flat is not None else _measured(depth_flat.take(idx))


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


def _first_last_lut() -> np.ndarray:
    """Flat (2, 256, 9) table over a byte of 8 pixel flags (np.packbits order, pixel 0 in the high
    bit) and j in 0..8: [0] the last set pixel before j (-1 if none), [1] the first at or after j
    (8 if none). Finding a bound's pixel in a byte is then one lookup, not a scan."""
    bits = np.unpackbits(np.arange(256, dtype=np.uint8)[:, None], axis=1)[:, None, :].astype(bool)
    i, j = np.arange(8), np.arange(9)[:, None]
    before, after = bits & (i < j), bits & (i >= j)
    last = np.where(before.any(axis=2), 7 - before[..., ::-1].argmax(axis=2), -1)
    first = np.where(after.any(axis=2), after.argmax(axis=2), 8)
    return np.stack([last, first]).ravel()


_LUT = _first_last_lut()
_STEPS = 4     # at most this many pixel-by-pixel steps before the rest of the bounds jump


def _lookup(byte: np.ndarray, j: np.ndarray, fwd: np.ndarray) -> np.ndarray:
    """In packed bytes: the first set pixel at or after j where fwd, else the last before j."""
    return _LUT.take((fwd * 256 + byte) * 9 + j)


def _packed(src: np.ndarray, is_mask: bool, lines: np.ndarray, across: bool) -> np.ndarray:
    """(len(lines), bytes) uint8: the measured pixels of the given rows (columns if across), 8 to a
    byte as np.packbits packs them. Only contiguous reads: rows are gathered whole; columns come from
    the band of columns that holds them, a row in every 8 at a time, each uint64 word of a row
    carrying 8 columns' flags (0 or 1) that shift into their bits without touching their neighbours.
    The pieces stay small: large temporaries cost page faults."""
    if not across:
        m = src[lines]
        return np.packbits(m if is_mask else _measured(m), axis=1)
    h, w = src.shape
    c0 = lines[0] - lines[0] % 8
    c1 = min(w, c0 + -(-(lines[-1] + 1 - c0) // 8) * 8)      # whole words where the image allows
    n = c1 - c0
    n8 = -(-n // 8) * 8
    words = np.zeros((-(-h // 8), n8 // 8), np.uint64)
    for i in range(min(8, h)):                                   # the bit of row i of each group of 8
        m = src[i::8, c0:c1]
        if not is_mask:
            m = _measured(m)
        if n != n8 or not m.flags.c_contiguous or m.dtype != bool:
            pad = np.zeros((m.shape[0], n8), bool)
            pad[:, :n] = m
            m = pad
        words[:m.shape[0]] |= m.view(np.uint64) << np.uint64(7 - i)
    return words.view(np.uint8)[:, lines - c0].T


def _jump(depth_flat: np.ndarray, valid_flat: np.ndarray | None, shape: tuple[int, int], pos: np.ndarray,
          flat: np.ndarray, across: np.ndarray, fwd: np.ndarray) -> np.ndarray:
    """The position of the nearest measured pixel beyond each bound (a hole) on its line, or just
    off the line (-1 or its length) if none. The lines are packed 8 pixels to a byte; a bound's
    pixel is looked up in its own byte, else in the nearest nonzero byte beyond it (a search among
    the nonzero bytes of those lines), so a wide no-data background costs a pass over a few lines,
    not a step per pixel."""
    h, w = shape
    # the lines the bounds lie on, rows numbered first and columns after them (h + column)
    line = np.where(across, h + flat % w, flat // w)
    present = np.zeros(h + w, bool)
    present[line] = True
    lines = np.flatnonzero(present)
    rank = (np.cumsum(present) - 1).take(line)
    n_rows = int(np.searchsorted(lines, h))
    src = (depth_flat if valid_flat is None else valid_flat).reshape(shape)
    is_mask = valid_flat is not None
    parts = [_packed(src, is_mask, lines[:n_rows], False).ravel()]
    if n_rows < lines.size:
        parts.append(_packed(src, is_mask, lines[n_rows:] - h, True).ravel())
    packed = np.concatenate(parts)                       # line after line, rows then columns
    row_bytes, col_bytes = -(-w // 8), -(-h // 8)
    n_bytes = np.where(across, col_bytes, row_bytes)
    line0 = np.where(across, n_rows * row_bytes + (rank - n_rows) * col_bytes, rank * row_bytes)
    g, o = np.divmod(pos, 8)
    # within the bound's own byte, the pixels past it
    own = _lookup(packed.take(line0 + g), o + fwd, fwd)
    # else the nearest nonzero byte beyond it on its line: the first key above, or the last below
    keys = np.append(np.flatnonzero(packed != 0), packed.size)    # and a sentinel past them all
    j = np.searchsorted(keys, line0 + g + fwd) - ~fwd
    byte = keys.take(np.maximum(j, 0))
    ok = np.where(fwd, byte < line0 + n_bytes, (j >= 0) & (byte >= line0))
    far = _lookup(packed.take(np.where(ok, byte, 0)), np.where(fwd, 0, 8), fwd)
    return np.where((own >= 0) & (own < 8), g * 8 + own,
                    np.where(ok, (byte - line0) * 8 + far, np.where(fwd, np.where(across, h, w), -1)))


def _extend(depth_flat: np.ndarray, valid_flat: np.ndarray | None, shape: tuple[int, int],
            bounds: list[tuple[np.ndarray, np.ndarray, bool, bool]]) -> None:
    """Move run bounds outward (in place) past holes the list lacks, to the nearest measured pixel.

    bounds: (positions, flat indices, outward is forward, along columns) per side. One gather finds
    the bounds on unlisted holes. Those step outward a pixel at a time while most of them meet a
    measurement at once (speckle); the rest jump (_jump). With nothing beyond, a bound lands just
    off the line (-1 or its length), as a run touching the border does.
    """
    h, w = shape
    sizes = np.cumsum([0] + [len(b[0]) for b in bounds])
    pos_all = np.concatenate([b[0] for b in bounds])
    flat_all = np.concatenate([b[1] for b in bounds])
    need = np.flatnonzero(np.concatenate([(b[0] >= 0) & (b[0] < (h if b[3] else w)) for b in bounds]))
    need = need[~_measured_at(depth_flat, valid_flat, flat_all.take(need))]
    if need.size == 0:
        return
    side = np.searchsorted(sizes, need, side="right") - 1
    across = np.array([b[3] for b in bounds]).take(side)
    fwd = np.array([b[2] for b in bounds]).take(side)
    pos, flat = pos_all.take(need), flat_all.take(need)
    length, step = np.where(across, h, w), np.where(across, w, 1)
    new = np.where(fwd, length, -1)                      # nothing beyond, unless found
    # short gaps (speckle) go pixel by pixel while that settles most of the bounds left
    act = np.arange(need.size)
    for k in range(1, _STEPS + 1):
        p = pos.take(act) + np.where(fwd.take(act), k, -k)
        on = (p >= 0) & (p < length.take(act))
        act, p = act[on], p[on]
        hit = _measured_at(depth_flat, valid_flat, flat.take(act) + (p - pos.take(act)) * step.take(act))
        new[act[hit]] = p[hit]
        act = act[~hit]
        if act.size == 0 or 2 * act.size > hit.size:
            break
    if act.size:
        new[act] = _jump(depth_flat, valid_flat, shape, pos.take(act), flat.take(act), across.take(act),
                         fwd.take(act))
    new_flat = flat + (new - pos) * step
    for i, b in enumerate(bounds):
        lo, hi = np.searchsorted(need, sizes[i:i + 2])
        b[0][need[lo:hi] - sizes[i]] = new[lo:hi]
        b[1][need[lo:hi] - sizes[i]] = new_flat[lo:hi]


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
        _extend(depth_flat, valid_flat, shape, [(pp_r, pf_r, False, False), (np_r, nf_r, True, False),
                                                (pp_c, pf_c, False, True), (np_c, nf_c, True, True)])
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
