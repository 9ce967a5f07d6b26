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
def _outward_index(plane: tuple[int, ...], side: tuple[int, ...], n_planes: int, half: int,
                   n_holds: int) -> np.ndarray:
    """Flat indices into stacked (n_holds * P, 2 half + 1) profiles that read them outward from O.

    Row i * F + f is finger f of hold i: along its plane from the centre bin to its own side.
    """
    steps = np.arange(half + 1)
    p = np.asarray(plane)[None, :, None] + (np.arange(n_holds) * n_planes)[:, None, None]
    s = np.asarray(side)[None, :, None]
    idx = (p * (2 * half + 1) + half + np.where(s > 0, steps, -steps)).reshape(n_holds * len(plane), half + 1)
    idx.flags.writeable = False
    return idx


_BLOCK = 10   # sweep samples per block of the first-contact search
_SPAN = 3     # blocks evaluated together


@lru_cache(maxsize=64)
def _sides(side: tuple[int, ...], n_holds: int) -> np.ndarray:
    """finger_side repeated for n_holds stacked holds (read-only, cached)."""
    out = np.tile(np.asarray(side), n_holds)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class _Sweep:
    """The closing sweep of a tip sampled against profile bins: fixed per gripper, bin size and length.

    Samples are also grouped in blocks of _BLOCK: for each block the bins its samples interpolate
    between (lo .. lo + width - 1) and the lowest the tip gets (v_max), so a whole block can be
    ruled out against the surface at once.
    """

    v_tip: np.ndarray      # (S,) downward tip position (float32, as rest and frac)
    phi_deg: np.ndarray    # (S,) sweep angle
    i0: np.ndarray         # (S,) bin left of the tip
    i1: np.ndarray         # (S,) i0 + 1
    frac: np.ndarray       # (S,) position between bin i0 and i0 + 1
    rest: np.ndarray       # (S,) 1 - frac
    s_axis: np.ndarray     # (half + 1,) outward distance of each bin
    block_bins: np.ndarray  # (width, n_blocks) bins touched by each block (repeated to fill)
    block_v_max: np.ndarray  # (n_blocks,) deepest tip position in each block
    span_j: np.ndarray     # (n_blocks, _SPAN * _BLOCK) samples of the _SPAN blocks from each block on
    span_i0: np.ndarray    # (n_blocks, _SPAN * _BLOCK) i0 of those samples (and rest, frac, v_tip below)
    span_rest: np.ndarray
    span_frac: np.ndarray
    span_v_tip: np.ndarray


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
    starts = np.arange(0, n, _BLOCK)
    lo = np.minimum.reduceat(i0, starts)
    hi = np.maximum.reduceat(i0, starts) + 1
    width = int((hi - lo).max()) + 1
    bins = np.minimum(lo[None, :] + np.arange(width)[:, None], hi[None, :])
    v_max = np.maximum.reduceat(v_tip.astype(f32), starts)
    # past the end: repeat the last sample
    span = np.minimum(starts[:, None] + np.arange(_SPAN * _BLOCK), n - 1)
    rest = (1 - frac).astype(f32)
    frac = frac.astype(f32)
    v_tip = v_tip.astype(f32)
    sw = _Sweep(v_tip, np.rad2deg(phi), i0, i0 + 1, frac, rest, np.arange(half + 1) * du, bins, v_max,
                span, i0[span], rest[span], frac[span], v_tip[span])
    for a in dataclasses.astuple(sw):
        a.flags.writeable = False
    return sw


def _gap(v_surf: np.ndarray, sw: _Sweep, rows: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Tip height above the surface (>= 0: in it) of finger rows at sweep samples j (broadcast)."""
    at = rows * v_surf.shape[1] + sw.i0.take(j)     # flat index of the bin left of the tip
    flat = v_surf.reshape(-1)
    vs = flat.take(at) * sw.rest.take(j)
    vs += flat.take(at + 1) * sw.frac.take(j)
    return np.subtract(sw.v_tip.take(j), vs, out=vs)


def _first_contact(v_surf: np.ndarray, sw: _Sweep) -> tuple[np.ndarray, np.ndarray]:
    """Per finger row, the first sweep sample whose tip is in the surface, and whether there is one.

    The same samples and arithmetic as testing all of them (np.argmax over the whole sweep), but a
    block of _BLOCK samples is only evaluated when the deepest its tip gets could reach the
    highest surface under it; most of the sweep stays well clear of the hold.
    """
    n_rows = v_surf.shape[0]
    low = np.fmin.reduce(v_surf[:, sw.block_bins], axis=1)                 # (rows, blocks), NaN: no data
    # 1e-3 mm of slack over float32 rounding keeps the test conservative
    maybe = np.asarray(sw.block_v_max - low >= -1e-3)
    first = np.zeros(n_rows, np.int64)
    contact = np.zeros(n_rows, bool)
    todo = np.flatnonzero(maybe.any(axis=1))
    # from each row's first candidate block on, _SPAN blocks at a time: a block in between that the
    # bound rules out holds no contact anyway, and the contact is nearly always among the first few
    # the samples of a span, and what _gap reads for them, come as whole rows of the span tables
    flat = v_surf.reshape(-1)
    width = v_surf.shape[1]
    block = np.argmax(maybe, axis=1).take(todo)      # the first pass has nearly every row: no row gather
    while todo.size:
        at = sw.span_i0.take(block, axis=0)
        at += todo[:, None] * width                                  # flat index of the bin left of the tip
        vs = flat.take(at) * sw.span_rest.take(block, axis=0)
        at += 1
        vs += flat.take(at) * sw.span_frac.take(block, axis=0)
        below = sw.span_v_tip.take(block, axis=0) >= vs            # as _gap(...) >= 0
        at_first = np.argmax(below, axis=1)
        hit = below[np.arange(len(todo)), at_first]                   # any sample below
        found = todo[hit]
        first[found] = sw.span_j[block[hit], at_first[hit]]
        contact[found] = True
        if hit.all():
            break
        miss, start = todo[~hit], block[~hit]
        cleared = np.arange(maybe.shape[1]) < (start + _SPAN)[:, None]
        maybe[miss] &= ~cleared
        todo = miss[maybe[miss].any(axis=1)]
        block = np.argmax(maybe[todo], axis=1)
    return first, contact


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


def _geometry(gripper: GripperModel, half: int, du: float, n_holds: int,
              step_deg: float) -> tuple[np.ndarray, _Sweep, np.ndarray, tuple[tuple[int, int, int, int], ...]]:
    """(outward index, sweep, finger sides, finger runs) for a gripper, looked up by identity: frame
    after frame the same frozen GripperModel comes back, and re-deriving the keys costs more than
    the lookup."""
    key = (id(gripper), half, du, n_holds, step_deg)
    hit = _GEOMETRY.get(key)
    if hit is not None and hit[0] is gripper:
        return hit[1]
    side = tuple(gripper.finger_side.tolist())
    out_idx = _outward_index(tuple(gripper.finger_plane.tolist()), side, gripper.n_planes, half, n_holds)
    data = (
        out_idx,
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


def _row_sums(a: np.ndarray) -> np.ndarray:
    """Sums over the window axis (-2) of a (..., K, N) array: adds of whole (..., N) slices, not one
    small reduction per row, which is most of the cost at K ~ 20 and hundreds of rows."""
    return a.sum(axis=-2)


def _wls(weights: np.ndarray, s: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted least-squares slope dv/ds and residual RMS over the window axis (-2) of weights
    (fits, window, rows), s and v (window, rows); NaN where too few points. Sums that do not
    depend on each other are stacked into one buffer and summed together."""
    buf = np.empty((3, *weights.shape))
    buf[0] = weights
    np.multiply(weights, s, out=buf[1])
    np.multiply(weights, v, out=buf[2])
    wsum, sws, swv = _row_sums(buf)
    with np.errstate(invalid="ignore", divide="ignore"):
        ds = s - (sws / wsum)[..., None, :]
        dv = v - (swv / wsum)[..., None, :]
        wds = weights * ds
        np.multiply(wds, dv, out=buf[0])
        np.multiply(wds, ds, out=buf[1])
        num, den = _row_sums(buf[:2])
        slope = num / den
        res = np.subtract(dv, slope[..., None, :] * ds, out=dv)
        res2 = np.multiply(weights, res, out=buf[0])
        res2 *= res
        rms = np.sqrt(_row_sums(res2) / wsum)
    few = np.count_nonzero(weights, axis=-2) < MIN_FIT_POINTS
    slope[few] = np.nan
    rms[few] = np.nan
    return slope, rms


def _nan_to_inf(x: np.ndarray) -> np.ndarray:
    """np.nan_to_num(x, nan=np.inf) (infinities to the largest finite floats), in fewer calls."""
    big = np.finfo(x.dtype).max
    out = np.clip(x, -big, big)
    np.copyto(out, np.inf, where=np.isnan(x))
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
    half, du = profiles.half, profiles.bin_mm
    n_fingers = gripper.finger_count
    reach_bins = min(half, math.ceil(gripper.reach_mm / du))
    under = profiles.h_smooth_mm[:, half - reach_bins: half + reach_bins + 1].reshape(n_holds, -1)
    top = np.fmax.reduce(under, axis=1)                                          # NaN: nothing seen
    o_height = np.repeat(top + gripper.palm_clearance_mm, n_fingers)           # (H F,)

    out_idx, sw, sides, runs = _geometry(gripper, half, du, n_holds, sweep_step_deg)
    # the sweep is the bulk of the work: float32 (1e-6 mm) is ample for where a tip meets the surface.
    # Each run of fingers reads its planes outward as one strided slice, written straight as float32
    # (the float64 difference rounded once, as .astype would)
    v_surf = np.empty((n_holds, n_fingers, half + 1), np.float32)
    smooth = profiles.h_smooth_mm.reshape(n_holds, -1, profiles.h_smooth_mm.shape[1])
    o_rows = o_height.reshape(n_holds, n_fingers, 1)
    for f0, f1, p0, side in runs:
        outward = smooth[:, p0 : p0 + f1 - f0, half:] if side > 0 else smooth[:, p0 : p0 + f1 - f0, half::-1]
        np.subtract(o_rows[:, f0:f1], outward, out=v_surf[:, f0:f1], casting="same_kind")
    v_surf = v_surf.reshape(n_holds * n_fingers, half + 1)
    first, contact = _first_contact(v_surf, sw)
    rows = np.arange(len(first))
    prev = np.maximum(first - 1, 0)
    g0, g1 = _gap(v_surf, sw, rows, np.stack([prev, first]))
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where((first > 0) & (g1 > g0), -g0 / (g1 - g0), 1.0)
    phi = sw.phi_deg
    phi_p = phi.take(prev)
    phi_c = np.deg2rad(phi_p + (phi.take(first) - phi_p) * np.minimum(np.maximum(t, 0), 1))
    s_c = gripper.pivot_radius_mm + gripper.finger_length_mm * np.cos(phi_c)
    v_c = gripper.pivot_drop_mm + gripper.finger_length_mm * np.sin(phi_c)

    # Slope: weighted least squares of v against s over the window, from raw bin means. Only the
    # bins that can fall in the window are gathered: a short band around each contact. The band
    # runs down the first axis (bins x rows), so the window sums are adds of whole rows.
    half_window = slope_window_mm / 2
    start = np.ceil((s_c - half_window) / du).astype(np.int64) - 1        # one spare bin each side
    cols = np.arange(int(2 * half_window / du) + 3)[:, None] + start
    s_band = cols * du
    window = np.abs(s_band - s_c) <= half_window
    window &= cols >= 0
    window &= cols <= half
    # out_idx is linear along each row: its first column plus the row's direction times the column
    row_start, row_step = out_idx[:, 0], out_idx[:, 1] - out_idx[:, 0]
    flat = np.maximum(cols, 0, out=cols)
    np.minimum(flat, half, out=flat)
    flat *= row_step
    flat += row_start
    covered_flat = profiles.covered.ravel()
    covered = covered_flat.take(flat)
    # observed: the camera measured most of the window, and the contact itself
    n_window = np.count_nonzero(window, axis=0)
    share = np.count_nonzero(covered & window, axis=0) / np.maximum(n_window, 1)
    at = np.minimum(np.maximum(np.rint(s_c / du).astype(np.int64), 0), half)
    at_contact = covered_flat.take(row_start + row_step * at)
    observed = contact & at_contact & (share >= min_observed_share)
    # measured counts where observed (nearly every row), all counts in the few other rows
    weights = profiles.count_observed.ravel().take(flat).astype(
        np.result_type(profiles.count_observed, profiles.count), copy=False)
    others = np.flatnonzero(~observed)
    if others.size:
        weights[:, others] = profiles.count.ravel().take(flat[:, others])
    weights *= window
    # weights > 0 only where a bin holds points, so the mean is finite wherever it is used
    v_pts = np.subtract(o_height, profiles.h_mean_mm.ravel().take(flat))
    np.copyto(v_pts, 0.0, where=weights <= 0)
    # A kink (the top edge of a hold, or where its flank meets the wall) inside the window bends a
    # straight fit; then the half of the window on the far side of the kink, which still holds the
    # contact, fits better and is used instead.
    lead = s_band <= s_c + KINK_OVERLAP_MM
    trail = s_band >= s_c - KINK_OVERLAP_MM
    # the whole window, its leading and its trailing half: three fits in one, (3, bins, rows)
    w3 = np.empty((3, *weights.shape), weights.dtype)
    w3[0] = weights
    np.multiply(weights, lead, out=w3[1])
    np.multiply(weights, trail, out=w3[2])
    (slope, slope_in, slope_out), (rms, rms_in, rms_out) = _wls(w3, s_band, v_pts)
    best_half = np.where(_nan_to_inf(rms_in) <= _nan_to_inf(rms_out), slope_in, slope_out)
    best_rms = np.fmin(rms_in, rms_out)
    bent = np.isfinite(best_rms) & (_nan_to_inf(rms) > KINK_RMS_RATIO * best_rms + KINK_RMS_FLOOR_MM)
    slope = np.where(bent, best_half, slope)
    slope_deg = np.rad2deg(np.arctan(slope))
    u_mm = np.where(contact, sides * s_c, np.nan)
    v_mm = np.where(contact, v_c, np.nan)
    slope_deg = np.where(contact, slope_deg, np.nan)
    return FingerFit(contact, u_mm, v_mm, slope_deg, observed, float("nan")), top
