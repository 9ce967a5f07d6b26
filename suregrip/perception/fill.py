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
    """Whether the pixels idx (clipped into the image) hold a measurement: valid_flat if given,
    else a positive finite depth. Clipping spares masking bounds just off the image first."""
    if valid_flat is not None:
        return valid_flat.take(idx, mode="clip")
    return _measured(depth_flat.take(idx, mode="clip"))


def _column_major(cols: np.ndarray, w: int) -> np.ndarray:
    """The permutation putting the (row-major) holes in column-major order, i.e. by column, then by
    list index. Packed into one int32 key, a plain sort of unique keys is much cheaper than a
    stable argsort."""
    n = cols.size
    bits = max(1, (n - 1).bit_length())
    if (w - 1).bit_length() + bits > 31:
        return np.argsort(cols, kind="stable")
    key = (cols << bits).astype(np.int32, copy=False)
    key |= np.arange(n, dtype=np.int32)
    key.sort()
    key &= (1 << bits) - 1
    return key.astype(np.intp)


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
_STEPS = 4     # pixels looked at one by one past a bound on an unlisted hole before it jumps


def _lookup(byte: np.ndarray, j: np.ndarray, fwd: np.ndarray) -> np.ndarray:
    """In packed bytes: the first set pixel at or after j where fwd, else the last before j."""
    return _LUT.take((fwd * 256 + byte) * 9 + j)


def _packed(src: np.ndarray, is_mask: bool, lines: np.ndarray, across: bool) -> np.ndarray:
    """(len(lines), bytes) uint8: the measured pixels of the given rows (columns if across), 8 to a
    byte as np.packbits packs them. Only contiguous reads: rows are gathered whole; columns come from
    the band of columns that holds them: as uint64 words each row carries 8 columns' flags (0 or 1),
    so the 8 rows of a group shift into their bits without touching their neighbours
    (np.packbits along columns is far slower)."""
    if not across:
        m = src[lines]
        return np.packbits(m if is_mask else _measured(m), axis=1)
    h, w = src.shape
    c0 = lines[0] - lines[0] % 8
    c1 = min(w, c0 + -(-(lines[-1] + 1 - c0) // 8) * 8)      # whole words where the image allows
    m = src[:, c0:c1] if is_mask else _measured(src[:, c0:c1])
    h8, n8 = -(-h // 8) * 8, -(-(c1 - c0) // 8) * 8
    if m.shape != (h8, n8) or not m.flags.c_contiguous:
        pad = np.zeros((h8, n8), bool)
        pad[:h, :c1 - c0] = m
        m = pad
    flags = m.view(np.uint64).reshape(h8 // 8, 8, n8 // 8)      # (group, row in it, word)
    words = flags[:, 0] << np.uint64(7)
    for i in range(1, 8):
        words |= flags[:, i] << np.uint64(7 - i)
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
    row, col = np.divmod(flat, w)
    line = np.where(across, col + h, row)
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
    keys = np.append(np.flatnonzero(packed), packed.size)          # and a sentinel past them all
    j = np.searchsorted(keys, line0 + g + fwd) - ~fwd
    byte = keys.take(j, mode="clip")                     # (j >= -1)
    ok = np.where(fwd, byte < line0 + n_bytes, (j >= 0) & (byte >= line0))
    far = _lookup(packed.take(np.where(ok, byte, 0)), np.where(fwd, 0, 8), fwd)
    return np.where((own >= 0) & (own < 8), g * 8 + own,
                    np.where(ok, (byte - line0) * 8 + far, np.where(fwd, np.where(across, h, w), -1)))


def _extend(depth_flat: np.ndarray, valid_flat: np.ndarray | None, shape: tuple[int, int],
            b_pos: np.ndarray, b_flat: np.ndarray, k: int, z: np.ndarray) -> None:
    """Move run bounds outward (in place) past holes the list lacks, to the nearest measured pixel.

    b_pos, b_flat: positions and flat indices of the runs' bounds, the R backward ones then the R
    forward ones, each the k row runs' then the column runs'; z: the depths there (clipped into
    the image), updated too. The bounds on unlisted holes look at the next _STEPS pixels beyond
    them in one block (speckle); only those with none measured jump (_jump). With nothing beyond,
    a bound lands just off the line (-1 or its length), as a run touching the border does.
    """
    h, w = shape
    r = b_pos.size // 2
    gap = ~(_measured(z) if valid_flat is None else valid_flat.take(b_flat, mode="clip"))
    gap[:r] &= b_pos[:r] >= 0
    gap[r:r + k] &= b_pos[r:r + k] < w
    gap[r + k:] &= b_pos[r + k:] < h
    need = np.flatnonzero(gap)
    if need.size == 0:
        return
    # need is sorted, so its sides come in four stretches: rows back, columns back, rows, columns
    s0, s1, s2 = np.searchsorted(need, (k, r, r + k)).tolist()
    pos, flat = b_pos.take(need), b_flat.take(need)
    step = np.empty(need.size, np.intp)                  # flat index change a pixel outward
    step[:s0], step[s0:s1], step[s1:s2], step[s2:] = -1, -w, 1, w
    room = np.empty(need.size, np.intp)                  # pixels beyond the bound on its line
    room[:s1] = pos[:s1]
    np.subtract(w - 1, pos[s1:s2], out=room[s1:s2])
    np.subtract(h - 1, pos[s2:], out=room[s2:])
    k_out = np.arange(1, _STEPS + 1)[:, None]
    hit = _measured_at(depth_flat, valid_flat, flat + step * k_out)       # (step, bound)
    hit &= room >= k_out
    # the first hit: a few wheres cost less than a reduction along the short axis
    dist = np.full(need.size, _STEPS)
    for i in range(_STEPS - 2, -1, -1):
        dist = np.where(hit[i], i + 1, dist)
    lost = np.flatnonzero(~hit.any(axis=0))
    if lost.size:
        across, fwd = np.zeros(need.size, bool), np.zeros(need.size, bool)
        across[s0:s1] = across[s2:] = fwd[s1:] = True
        p = pos.take(lost)
        far = _jump(depth_flat, valid_flat, shape, p, flat.take(lost), across.take(lost), fwd.take(lost))
        dist[lost] = np.abs(far - p)
    flat += step * dist
    pos[:s1] -= dist[:s1]
    pos[s1:] += dist[s1:]
    b_pos[need] = pos
    b_flat[need] = flat
    z[need] = depth_flat.take(flat, mode="clip")


_RAMP = np.arange(0.0)


def _ramp(n: int) -> np.ndarray:
    """0.0, 1.0, ..., n - 1 (read only): a float arange costs more than the arithmetic it feeds."""
    global _RAMP
    ramp = _RAMP
    if ramp.size < n:
        ramp = np.arange(float(max(n, 2 * ramp.size)))
        ramp.flags.writeable = False
        _RAMP = ramp
    return ramp[:n]


def _values(z: np.ndarray, scale: np.float32, first: np.ndarray, length: np.ndarray, b_pos: np.ndarray,
            k: int, shape: tuple[int, int]) -> np.ndarray:
    """Linear interpolation between each run's bounds (z, b_pos: their depths and positions, laid
    out as in _extend); one-sided runs take the one neighbour, runs with none NaN. first: each
    run's first index minus its first position, so a hole's distance from the run's backward
    bound is its index minus first minus that bound's position. Everything but the last step is
    per run; that spreads the runs over their holes with np.repeat (much cheaper than gathering by
    a run index), in float64 throughout: exact for these integers and for the float32 base, so the
    values are those of float32 base + slope * distance."""
    h, w = shape
    r = length.size
    z = z.astype(np.float32)
    if scale != 1:
        z *= scale
    zp, zn, p_pos, n_pos = z[:r], z[r:], b_pos[:r], b_pos[r:]
    has_p = p_pos >= 0
    has_n = np.empty(r, bool)
    np.less(n_pos[:k], w, out=has_n[:k])
    np.less(n_pos[k:], h, out=has_n[k:])
    base = np.where(has_n, zn, np.float32(np.nan))
    np.copyto(base, zp, where=has_p)
    slope = np.where(has_p & has_n, (zn - zp) / (n_pos - p_pos), 0.0)     # n_pos - p_pos >= 2
    dist = np.repeat((first + p_pos).astype(np.float64), length)
    np.subtract(_ramp(dist.size), dist, out=dist)
    dist *= np.repeat(slope, length)
    return np.add(np.repeat(base.astype(np.float64), length), dist, out=dist)


def hole_fill_values(depth_flat: np.ndarray, holes: np.ndarray, shape: tuple[int, int],
                     scale: float = 1.0, valid_flat: np.ndarray | None = None,
                     complete: bool = False) -> np.ndarray:
    """fill_holes' value (float64, NaN if none) at the listed holes (flat indices, ascending).

    depth_flat: the flat image in any dtype, depth = depth_flat * scale in float32 (as the
    pipeline converts a frame); valid_flat: which pixels are measured (default: positive finite
    depth). The holes may be any subset of the image's holes; complete: they are all of them
    (which spares looking past unlisted ones). Rows and columns alike: a run is a stretch of
    consecutive listed holes on one line, bounded by the nearest measured pixels on either side.
    Both passes share one set of arrays (the holes row-major, then column-major): the cost is
    mostly per numpy call.
    """
    h, w = shape
    holes = np.asarray(holes)
    n = holes.size
    if n == 0:
        return np.empty(0)
    # the per-hole arrays in int32 where it holds the flat indices: half the memory traffic
    small = np.int32 if (h + 2) * (w + 1) < 2**31 else np.intp
    holes = holes.astype(small, copy=False)
    rows = holes // w
    cols = holes - rows * w
    order = _column_major(cols, w)
    pos = np.empty(2 * n, small)                         # the position on the line
    flat = np.empty(2 * n, small)
    pos[:n] = cols
    rows.take(order, out=pos[n:], mode="clip")           # (clip: unbuffered)
    flat[:n] = holes
    holes.take(order, out=flat[n:], mode="clip")         # (clip: unbuffered)
    new = np.empty(2 * n, bool)                          # a run starts here: not the next pixel on
    key = holes + rows                                   # r (w + 1) + c: a row's end is no neighbour
    np.not_equal(key[1:], key[:-1] + 1, out=new[1:n])
    np.not_equal(flat[n + 1:], flat[n:-1] + w, out=new[n + 1:])
    new[0] = new[n] = True
    starts = np.flatnonzero(new)
    r = starts.size
    k = int(np.searchsorted(starts, n))                  # the row runs come first
    # the runs' bounds: the pixels just before (the first r) and just after (the last r) them
    bound = np.empty(2 * r, np.intp)
    bound[:r] = starts
    np.subtract(starts[1:], 1, out=bound[r:-1])
    bound[-1] = 2 * n - 1
    b_pos, b_flat = pos.take(bound).astype(np.intp), flat.take(bound).astype(np.intp)
    first = starts - b_pos[:r]
    b_pos[:r] -= 1
    b_pos[r:] += 1
    b_flat[:k] -= 1
    b_flat[k:r] -= w
    b_flat[r:r + k] += 1
    b_flat[r + k:] += w
    z = depth_flat.take(b_flat, mode="clip")             # (clipped: bounds just off the image)
    if not complete:
        _extend(depth_flat, valid_flat, shape, b_pos, b_flat, k, z)
    values = _values(z, np.float32(scale), first, bound[r:] - starts + 1, b_pos, k, shape)
    out = np.empty(n)
    out[order] = values[n:]
    return np.fmax(values[:n], out, out=out)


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
