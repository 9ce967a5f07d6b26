"""Fit the gripper to the sections of one handhold: where each spine tip lands, and the slope there.

The centre O sits palm_clearance_mm above the highest point under the gripper. Each tip sweeps its
arc about the pivot as the finger closes; the contact is the first point of the sweep that meets
the surface (an arc-polyline intersection, refined linearly between sweep samples). The slope is a
weighted line fit over slope_window_mm of section around the contact, measured points only when
there are enough of them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from suregrip.gripper.model import GripperModel
from suregrip.perception.sections import SectionProfiles


@dataclass(frozen=True)
class FingerFit:
    """Per-finger results, arrays of length finger_count (finger k at index k-1)."""

    contact: np.ndarray        # bool
    u_mm: np.ndarray           # signed, along the section from O; NaN without contact
    v_mm: np.ndarray           # downward from O; NaN without contact
    slope_deg: np.ndarray      # surface inclination at the contact, positive when falling away from O
    observed: np.ndarray       # bool: most of the fit window was measured, not hole-filled
    top_relief_mm: float       # highest relief under the gripper; O is palm_clearance_mm above it


@lru_cache(maxsize=64)
def _outward_rows(plane: tuple[int, ...], side: tuple[int, ...], n_planes: int, half: int,
                  n_holds: int) -> tuple[np.ndarray, np.ndarray]:
    """Where finger rows read stacked (n_holds * P, 2 half + 1) profiles outward from O: bin k of row
    i * F + f (finger f of hold i, along its plane from the centre bin to its own side) is at flat
    index row_start + row_step * k (read-only, cached)."""
    p = (np.asarray(plane)[None, :] + (np.arange(n_holds) * n_planes)[:, None]).reshape(-1)
    row_start = p * (2 * half + 1) + half
    row_step = np.tile(np.where(np.asarray(side) > 0, 1, -1), n_holds)
    row_start.flags.writeable = row_step.flags.writeable = False
    return row_start, row_step


_BLOCK = 10   # sweep samples per block of the first-contact search
_SPAN = 3     # blocks evaluated together in the first pass (nearly every row has its contact there) ...
_SPAN_MORE = 12  # ... and in later passes (the few rows left, which mostly leave and re-enter the surface)
_PREV = np.array([[1], [0]])  # the sample before the first contact, and the contact


@lru_cache(maxsize=64)
def _sides(side: tuple[int, ...], n_holds: int) -> np.ndarray:
    """finger_side repeated for n_holds stacked holds (read-only, cached)."""
    out = np.tile(np.asarray(side), n_holds)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class _Span:
    """The n_blocks blocks of sweep samples from each block on, led by the sample before the block
    (its gap refines the contact; it never touches, as the search only reaches a block when those
    before it are clear). Past the end of the sweep the last sample is repeated."""

    n_blocks: int
    j: np.ndarray          # (blocks, C) sample index
    at: np.ndarray         # (2, blocks, C) bin left of the tip, and right of it
    w: np.ndarray          # (2, blocks, C) their interpolation weights 1 - frac and frac (float32)
    v_tip: np.ndarray      # (blocks, C) downward tip position (float32)


@dataclass(frozen=True)
class _Sweep:
    """The closing sweep of a tip sampled against profile bins: fixed per gripper, bin size and length.

    The sweep only reads bins bin0 .. bin0 + n_bins - 1 of the outward profile, so only those are
    sampled (bin indices below are relative to bin0). Samples are also grouped in blocks of _BLOCK:
    for each block the bins its samples interpolate between (lo .. lo + width - 1) and the lowest
    the tip gets (v_max), so a whole block can be ruled out against the surface at once.
    """

    phi_deg: np.ndarray    # (S,) sweep angle
    bin0: int              # first bin the sweep reads
    n_bins: int            # bins read from bin0 on
    block_lo: np.ndarray   # (n_blocks,) first bin touched by each block
    block_width: int       # bins touched by a block, at most (lo .. lo + width - 1)
    block_reach: np.ndarray  # (n_blocks,) the block may touch where the surface is <= this (float32)
    spans: tuple[_Span, _Span]  # of _SPAN blocks (first pass) and _SPAN_MORE blocks (later passes)
    # the contact angle between sample j - 1 and j is phi_from[j] + phi_step[j] * t
    phi_from: np.ndarray   # (2, S): phi_deg[max(j - 1, 0)] and phi_deg[j] - that


@lru_cache(maxsize=64)
def _sweep(pivot_radius_mm: float, pivot_drop_mm: float, finger_length_mm: float, open_deg: float,
           closed_deg: float, step_deg: float, du: float, half: int) -> _Sweep:
    """Tip path (GripperModel.tip_path) and its interpolation weights, cached per gripper and bins."""
    phi = np.deg2rad(np.arange(open_deg, closed_deg + step_deg / 2, step_deg))
    s_tip = pivot_radius_mm + finger_length_mm * np.cos(phi)
    v_tip = pivot_drop_mm + finger_length_mm * np.sin(phi)
    pos = np.clip(s_tip / du, 0, half)
    i0 = np.minimum(np.floor(pos).astype(np.int64), half - 1)
    frac = pos - i0
    f32 = np.float32
    n = len(phi)
    bin0 = int(i0.min())
    i0 = i0 - bin0
    starts = np.arange(0, n, _BLOCK)
    lo = np.minimum.reduceat(i0, starts)
    hi = np.maximum.reduceat(i0, starts) + 1
    width = int((hi - lo).max()) + 1
    v_max = np.maximum.reduceat(v_tip.astype(f32), starts)
    # A block may touch where v_max - surface >= -1e-3 in float32 (1e-3 mm of slack over float32
    # rounding keeps the test conservative): as the difference only falls with the surface, that is
    # surface <= the largest float32 passing the test, one comparison per block.
    def ok(x: np.ndarray) -> np.ndarray:
        return v_max - x >= f32(-1e-3)

    reach = v_max + f32(1e-3)
    while ok(up := np.nextafter(reach, f32(np.inf))).any():
        reach = np.where(ok(up), up, reach)
    while not ok(reach).all():
        reach = np.where(ok(reach), reach, np.nextafter(reach, f32(-np.inf)))
    rest = (1 - frac).astype(f32)
    frac = frac.astype(f32)
    v_tip = v_tip.astype(f32)
    spans = []
    for n_blocks in (_SPAN, _SPAN_MORE):
        j = np.clip(starts[:, None] + np.arange(-1, n_blocks * _BLOCK), 0, n - 1)
        w = np.stack([rest[j], frac[j]])
        w[:, 0, 0] = np.nan    # block 0 has no sample before it: its lead (sample 0 again) gets a NaN gap
        spans.append(_Span(n_blocks, j, np.stack([i0[j], i0[j] + 1]), w, v_tip[j]))
    phi_deg = np.rad2deg(phi)
    phi_prev = phi_deg[np.maximum(np.arange(n) - 1, 0)]
    sw = _Sweep(phi_deg, bin0, int(i0.max()) + 2, lo, width, reach, (spans[0], spans[1]),
                np.stack([phi_prev, phi_deg - phi_prev]))
    for a in (*dataclasses.astuple(sw), *(x for sp in spans for x in dataclasses.astuple(sp))):
        if isinstance(a, np.ndarray):
            a.flags.writeable = False
    return sw


def _window_min(x: np.ndarray, n: int) -> np.ndarray:
    """fmin over the n elements from each of x (1-D; the last n - 1 entries are left undefined), by
    doubling windows: a few contiguous passes instead of a gather of every window."""
    out = np.empty_like(x)
    cur, done = x, 1
    while done < n:
        step = min(done, n - done)
        size = len(cur) - step
        cur = np.fmin(cur[:size], cur[step:], out=out[:size] if done + step >= n else None)
        done += step
    if cur is x:
        return x
    return out


@lru_cache(maxsize=64)
def _row_index(n_rows: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """arange(n_rows), and each row's flat offset in (n_rows, width) as a column (read-only, cached)."""
    rows = np.arange(n_rows)
    offset = (rows * width)[:, None]
    rows.flags.writeable = offset.flags.writeable = False
    return rows, offset


def _no_contact(n_rows: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """_first_contact's result before any row is searched."""
    return np.zeros(n_rows, np.int64), np.zeros(n_rows, bool), np.zeros((2, n_rows), np.float32)


def _first_contact(v_surf: np.ndarray, sw: _Sweep) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per finger row, the first sweep sample whose tip is in the surface, whether there is one, and
    the tip's height above the surface (>= 0: in it) at that sample and the one before, (2, rows).

    The same samples and arithmetic as testing all of them (np.argmax over the whole sweep), but a
    block of _BLOCK samples is only evaluated when the deepest its tip gets could reach the
    highest surface under it; most of the sweep stays well clear of the hold. Rows without a
    contact get arbitrary sample and gaps.
    """
    n_rows, width = v_surf.shape
    flat = v_surf.reshape(-1)
    # the lowest surface over block_width bins from each bin (v_surf rows end in block_width - 1 NaN
    # bins, so no window reaches into the next row): at least as low as under the block itself
    low = _window_min(flat, sw.block_width).reshape(n_rows, width)[:, sw.block_lo]  # (rows, blocks), NaN: no data
    maybe = low <= sw.block_reach
    block = maybe.argmax(axis=1)
    todo = maybe.any(axis=1).nonzero()[0]
    all_rows, row_offset = _row_index(n_rows, width)
    if todo.size < n_rows:
        block = block.take(todo)
        row_offset = (todo * width)[:, None]
    first = contact = gaps = None
    # from each row's first candidate block on, a span of blocks at a time: a block in between that
    # the bound rules out holds no contact anyway, and the contact is nearly always in the first span;
    # the samples of a span, and what they read, come as whole rows of the span tables
    span = sw.spans[0]
    while todo.size:
        at = span.at.take(block, axis=1)
        at += row_offset                                             # flat index of the bins about the tip
        vs = flat.take(at)
        vs *= span.w.take(block, axis=1)
        vs = np.add(vs[0], vs[1], out=vs[0])                         # the surface under the tip
        gap = np.subtract(span.v_tip.take(block, axis=0), vs, out=vs)
        below = gap >= 0
        at_first = below.argmax(axis=1)
        rows = all_rows[: todo.size]
        hit = below[rows, at_first]                                   # any sample below
        j = span.j[block, at_first]
        g = gap[rows, at_first - _PREV]          # the span's lead sample when the first is its own
        if first is None and todo.size == n_rows:                    # the first pass, over every row
            first, contact, gaps = j, hit, g
        else:
            if first is None:
                first, contact, gaps = _no_contact(n_rows)
            first[todo] = j
            contact[todo] = hit
            gaps[:, todo] = g
        if hit.all():
            break
        miss, start = todo[~hit], block[~hit]
        cleared = np.arange(maybe.shape[1]) < (start + span.n_blocks)[:, None]
        span = sw.spans[1]
        left = maybe[miss]
        left &= ~cleared
        more = left.any(axis=1)
        todo = miss[more]
        block = left[more].argmax(axis=1)
        row_offset = (todo * width)[:, None]
    if first is None:                                                # no row can touch
        first, contact, gaps = _no_contact(n_rows)
    return first, contact, gaps


_GEOMETRY: dict[tuple, tuple] = {}


@lru_cache(maxsize=64)
def _finger_runs(plane: tuple[int, ...], side: tuple[int, ...]) -> tuple[tuple[int, int, int, int], ...]:
    """Fingers f0 .. f1 - 1 on consecutive planes p0 .. and one side: (f0, f1, p0, side) per run, so
    the outward profiles of a run are one strided slice of every hold's planes."""
    runs: list[list[int]] = []
    for f, (p, s) in enumerate(zip(plane, side, strict=True)):
        if runs and runs[-1][3] == s and runs[-1][2] + f - runs[-1][0] == p:
            runs[-1][1] = f + 1
        else:
            runs.append([f, f + 1, p, s])
    return tuple((f0, f1, p0, s) for f0, f1, p0, s in runs)


def _geometry(gripper: GripperModel, half: int, du: float, n_holds: int, step_deg: float
              ) -> tuple[np.ndarray, np.ndarray, _Sweep, np.ndarray, tuple[tuple[int, int, int, int], ...]]:
    """(outward row start, outward row step, sweep, finger sides, finger runs) for a gripper, looked
    up by identity: frame after frame the same frozen GripperModel comes back, and re-deriving the
    keys costs more than the lookup. Outward row i * F + f reads bin k of its profile at flat index
    row_start + row_step * k of the stacked (n_holds * P, 2 half + 1) profiles."""
    key = (id(gripper), half, du, n_holds, step_deg)
    hit = _GEOMETRY.get(key)
    if hit is not None and hit[0] is gripper:
        return hit[1]
    side = tuple(gripper.finger_side.tolist())
    data = (
        *_outward_rows(tuple(gripper.finger_plane.tolist()), side, gripper.n_planes, half, n_holds),
        _sweep(gripper.pivot_radius_mm, gripper.pivot_drop_mm, gripper.finger_length_mm, gripper.open_deg,
               gripper.closed_deg, step_deg, du, half),
        _sides(side, n_holds),
        _finger_runs(tuple(gripper.finger_plane.tolist()), side),
    )
    if len(_GEOMETRY) > 64:
        _GEOMETRY.clear()
    _GEOMETRY[key] = (gripper, data)   # the model is kept alive with its entry, so its id stays its own
    return data


KINK_OVERLAP_MM = 1.0       # each half-window reaches this far past the contact
KINK_RMS_RATIO = 1.5        # the full window is bent when its residual exceeds a half's by this much ...
KINK_RMS_FLOOR_MM = 0.4     # ... plus this (1 mm depth steps and noise leave ~0.3 mm on a straight flank)
MIN_FIT_POINTS = 4
_KINK_REACH = np.array([[KINK_OVERLAP_MM], [-KINK_OVERLAP_MM]])


@lru_cache(maxsize=16)
def _band_steps(n_band: int) -> np.ndarray:
    """(n_band, 1) offsets of the band bins from the first window bin: one spare bin before it."""
    k = (np.arange(n_band) - 1)[:, None]
    k.flags.writeable = False
    return k


def _wls(buf: np.ndarray, sv: np.ndarray) -> np.ndarray:
    """Weighted least-squares slope dv/ds and residual RMS of several fits over the window axis (-2).

    buf is (4, fits, window, rows) with the weights of each fit in buf[0], the rest scratch (one
    buffer, so the passes reuse memory that is already in cache); sv is (s, v) (2, window, rows).
    Returns (slope, rms) (2, fits, rows), NaN where fewer than MIN_FIT_POINTS bins hold points.
    Every fit is a sum over bins in bin order (adds of whole rows), and quantities that do not
    depend on each other are stacked and computed in one call each.
    """
    w = buf[0]
    np.multiply(w, sv[:, None], out=buf[1:3])                         # w s, w v
    np.greater(w, 0, out=buf[3])                                      # 1.0 where a bin holds points
    sums = np.add.reduce(buf, axis=2)                             # (4, fits, rows)
    mean = sums[1:3] / sums[0]                                        # (2, fits, rows): of s and v
    d = np.subtract(sv[:, None], mean[:, :, None, :], out=buf[1:3])   # (ds, dv)
    ds, dv = d
    wds = np.multiply(w, ds, out=buf[3])
    den = np.add.reduce(np.multiply(ds, wds, out=ds), axis=1)         # sum of (w ds) ds
    num = np.add.reduce(np.multiply(wds, dv, out=wds), axis=1)        # sum of (w ds) dv
    out = np.empty((2, *w.shape[::2]))
    slope = np.divide(num, den, out=out[0])
    ds = np.subtract(sv[0], mean[0][:, None, :], out=ds)              # ds again (its buffer was reused)
    tmp = buf[3]
    res = np.subtract(dv, np.multiply(slope[:, None, :], ds, out=tmp), out=dv)
    res2 = np.multiply(w, res, out=tmp)
    res2 *= res
    rms = np.add.reduce(res2, axis=1, out=out[1])
    rms /= sums[0]
    np.sqrt(rms, out=rms)
    np.copyto(out, np.nan, where=sums[3] < MIN_FIT_POINTS)
    return out


def split_fits(stacked: FingerFit, top_relief_mm: np.ndarray, n_fingers: int) -> list[FingerFit]:
    """Per-hold FingerFit views of a stacked fit (finger_count rows per hold)."""
    fits = []
    for i in range(len(top_relief_mm)):
        f = slice(i * n_fingers, (i + 1) * n_fingers)
        fits.append(FingerFit(contact=stacked.contact[f], u_mm=stacked.u_mm[f], v_mm=stacked.v_mm[f],
                              slope_deg=stacked.slope_deg[f], observed=stacked.observed[f],
                              top_relief_mm=float(top_relief_mm[i])))
    return fits


def fit_fingers_arrays(profiles: SectionProfiles, n_holds: int, gripper: GripperModel,
                       slope_window_mm: float = 8.0, min_observed_share: float = 0.5,
                       sweep_step_deg: float = 0.1) -> tuple[FingerFit, np.ndarray]:
    """Fit the gripper to n_holds holds whose profiles are stacked hold after hold: one FingerFit of
    n_holds * finger_count rows, and each hold's top relief (one pass of array work per frame)."""
    with np.errstate(invalid="ignore", divide="ignore"):   # NaN rows (no data, too few points) are expected
        return _fit(profiles, n_holds, gripper, slope_window_mm, min_observed_share, sweep_step_deg)


def _share(covered: np.ndarray, part: np.ndarray) -> np.ndarray:
    """Per row (axis 1), the share of the `part` bins that are covered (0 where part is empty)."""
    n = np.add.reduce(part.view(np.uint8), axis=0, dtype=np.uint16)
    hit = np.add.reduce((covered & part).view(np.uint8), axis=0, dtype=np.uint16)
    return hit / np.maximum(n, 1)


def _fit(profiles: SectionProfiles, n_holds: int, gripper: GripperModel, slope_window_mm: float,
         min_observed_share: float, sweep_step_deg: float) -> tuple[FingerFit, np.ndarray]:
    half, du = profiles.half, profiles.bin_mm
    n_fingers = gripper.finger_count
    n_rows = n_holds * n_fingers
    reach_bins = min(half, math.ceil(gripper.reach_mm / du))
    smooth = profiles.h_smooth_mm.reshape(n_holds, -1, profiles.h_smooth_mm.shape[1])
    top = np.fmax.reduce(smooth[:, :, half - reach_bins: half + reach_bins + 1], axis=(1, 2))  # NaN: nothing seen
    o_height = np.add(top, gripper.palm_clearance_mm)[:, None]                # (H, 1): over each hold's fingers

    row_start, row_step, sw, sides, runs = _geometry(gripper, half, du, n_holds, sweep_step_deg)
    # the sweep is the bulk of the work: float32 (1e-6 mm) is ample for where a tip meets the surface.
    # Each run of fingers reads the bins the sweep reaches on its planes outward as one strided
    # slice, written straight as float32 (the float64 difference rounded once, as .astype would)
    b0, b1 = half + sw.bin0, half + sw.bin0 + sw.n_bins
    r0, r1 = half - sw.bin0, half - sw.bin0 - sw.n_bins
    v_surf = np.empty((n_holds, n_fingers, sw.n_bins + sw.block_width - 1), np.float32)
    v_surf[:, :, sw.n_bins:] = np.nan
    o_rows = o_height[:, :, None]
    for f0, f1, p0, side in runs:
        p = slice(p0, p0 + f1 - f0)
        outward = smooth[:, p, b0:b1] if side > 0 else smooth[:, p, r0: r1 if r1 >= 0 else None: -1]
        np.subtract(o_rows, outward, out=v_surf[:, f0:f1, : sw.n_bins], casting="same_kind")
    first, contact, (g0, g1) = _first_contact(v_surf.reshape(n_rows, -1), sw)
    # the contact between the sample before (g0 < 0) and the first in (g1 >= 0): t in (0, 1]; 1 when
    # the sweep starts in the surface (g0 NaN) and in rows without contact (whose t is not used)
    t = np.ones_like(g0)
    np.divide(g0, np.subtract(g0, g1), out=t, where=g1 > g0)      # -g0 / (g1 - g0)
    phi_from, phi_step = sw.phi_from.take(first, axis=1)
    # (s, v) of the contact, and later the signed u, v and slope: the outputs share one buffer
    res = np.empty((3, n_rows))
    phi_c = np.deg2rad(np.add(phi_from, np.multiply(phi_step, t, out=phi_step), out=phi_from))
    sc = res[:2]
    np.cos(phi_c, out=sc[0])
    np.sin(phi_c, out=sc[1])
    sc *= gripper.finger_length_mm
    s_c = np.add(sc[0], gripper.pivot_radius_mm, out=sc[0])
    np.add(sc[1], gripper.pivot_drop_mm, out=sc[1])                    # v_c, the output v_mm

    # Slope: weighted least squares of v against s over the window, from raw bin means. Only the
    # bins that can fall in the window are gathered: a short band around each contact. The band
    # runs down the first axis (bins x rows), so the window sums are adds of whole rows.
    half_window = slope_window_mm / 2
    start = np.subtract(s_c, half_window)
    start /= du
    np.ceil(start, out=start)
    n_band = int(2 * half_window / du) + 3
    cols = _band_steps(n_band) + start.astype(np.int64)                     # one spare bin each side
    sv = np.empty((2, n_band, n_rows))
    s_band = np.multiply(cols, du, out=sv[0])
    window = np.abs(np.subtract(s_band, s_c, out=sv[1]), out=sv[1]) <= half_window
    window &= cols.view(np.uint64) <= half                                  # 0 <= cols <= half
    flat = np.minimum(np.maximum(cols, 0, out=cols), half, out=cols)
    flat *= row_step
    flat += row_start
    covered_flat = profiles.covered.ravel()
    covered = covered_flat.take(flat)
    # observed: the camera measured most of the window on each side of the contact, and the contact
    # itself. One side is not enough: next to a shadow (a flank the hold hides from the camera) the
    # window's measured half is the hold's top or the wall beyond, whose slope is not the flank's.
    covered &= window
    inner = s_band < s_c
    outer = s_band > s_c
    inner &= window
    outer &= window
    share = np.minimum(_share(covered, inner), _share(covered, outer))
    at = np.rint(s_c / du).astype(np.int64)
    np.minimum(np.maximum(at, 0, out=at), half, out=at)
    at *= row_step
    at += row_start
    observed = contact & covered_flat.take(at)
    observed &= share >= min_observed_share
    # the window weights of the three fits (whole window, leading and trailing half) and scratch for
    # _wls; weights are the measured counts where observed (nearly every row), all counts elsewhere
    wls_buf = np.empty((4, 3, n_band, n_rows))
    weights = wls_buf[0, 0]
    if profiles.count_observed.dtype == weights.dtype:
        profiles.count_observed.ravel().take(flat, out=weights)
    else:
        weights[...] = profiles.count_observed.ravel().take(flat)
    others = (~observed).nonzero()[0]
    if others.size:
        weights[:, others] = profiles.count.ravel().take(flat[:, others])
    weights *= window
    # weights > 0 only where a bin holds points, so the mean is finite wherever it is used
    v_pts = sv[1]
    by_hold = (n_band, n_holds, n_fingers)
    np.subtract(o_height, profiles.h_mean_mm.ravel().take(flat).reshape(by_hold), out=v_pts.reshape(by_hold))
    np.putmask(v_pts, weights <= 0, 0.0)                               # (copyto where= is slower)
    # A kink (the top edge of a hold, or where its flank meets the wall) inside the window bends a
    # straight fit; then the half of the window on the far side of the kink, which still holds the
    # contact, fits better and is used instead. The halves' weights are the window's times their masks.
    masks = np.empty((2, n_band, n_rows), bool)
    lead_end, trail_start = s_c + _KINK_REACH                            # s_c + and - KINK_OVERLAP_MM
    np.less_equal(s_band, lead_end, out=masks[0])
    np.greater_equal(s_band, trail_start, out=masks[1])
    np.multiply(weights, masks, out=wls_buf[0, 1:])
    (slope, slope_in, slope_out), (rms, rms_in, rms_out) = _wls(wls_buf, sv)
    # the better half, by its residual (a half without a fit loses); used only where one half has a fit
    best_rms = np.fmin(rms_in, rms_out)
    best_half = np.where(rms_in == best_rms, slope_in, slope_out)
    bound = np.multiply(best_rms, KINK_RMS_RATIO)
    bound += KINK_RMS_FLOOR_MM
    # bent: the whole window's residual (none counts as infinite) above the bound of a half that has one
    bent = np.fmin(rms, np.inf) > bound
    slope = np.where(bent, best_half, slope)
    np.multiply(s_c, sides, out=res[0])
    np.rad2deg(np.arctan(slope, out=slope), out=res[2])
    np.copyto(res, np.nan, where=~contact)
    observed &= np.isfinite(res[2])    # a slope the measured points could not fix is not observed
    res[2, ~observed] = np.nan          # a contact the camera did not see has no measured slope
    u_mm, v_mm, slope_deg = res
    return FingerFit(contact, u_mm, v_mm, slope_deg, observed, float("nan")), top
