"""Fit the gripper to the sections of one handhold: where each spine tip lands, and the slope there.

The centre O sits palm_clearance_mm above the highest point under the gripper. Each tip sweeps its
arc about the pivot as the finger closes; the contact is the first point of the sweep that meets
the surface (an arc-polyline intersection, refined linearly between sweep samples). The slope is a
weighted line fit over slope_window_mm of section around the contact, measured points only when
there are enough of them.
"""

from __future__ import annotations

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
    sw = _Sweep(v_tip.astype(f32), np.rad2deg(phi), i0, i0 + 1, frac.astype(f32), (1 - frac).astype(f32),
                np.arange(half + 1) * du, bins, v_max)
    for a in (sw.v_tip, sw.phi_deg, sw.i0, sw.i1, sw.frac, sw.rest, sw.s_axis, sw.block_bins, sw.block_v_max):
        a.flags.writeable = False
    return sw


def _gap(v_surf: np.ndarray, sw: _Sweep, rows: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Tip height above the surface (>= 0: in it) of finger rows at sweep samples j (broadcast)."""
    vs = v_surf[rows, sw.i0[j]] * sw.rest[j]
    vs += v_surf[rows, sw.i1[j]] * sw.frac[j]
    return np.subtract(sw.v_tip[j], vs, out=vs)


def _first_contact(v_surf: np.ndarray, sw: _Sweep) -> tuple[np.ndarray, np.ndarray]:
    """Per finger row, the first sweep sample whose tip is in the surface, and whether there is one.

    The same samples and arithmetic as testing all of them (np.argmax over the whole sweep), but a
    block of _BLOCK samples is only evaluated when the deepest its tip gets could reach the
    highest surface under it; most of the sweep stays well clear of the hold.
    """
    n_rows = v_surf.shape[0]
    n = len(sw.i0)
    low = np.fmin.reduce(v_surf[:, sw.block_bins], axis=1)                 # (rows, blocks), NaN: no data
    # 1e-3 mm of slack over float32 rounding keeps the test conservative
    maybe = np.asarray(sw.block_v_max - low >= -1e-3)
    first = np.zeros(n_rows, np.int64)
    contact = np.zeros(n_rows, bool)
    todo = np.flatnonzero(maybe.any(axis=1))
    offsets = np.arange(_BLOCK)
    while todo.size:
        block = np.argmax(maybe[todo], axis=1)
        j = block[:, None] * _BLOCK + offsets
        valid = j < n
        below = (_gap(v_surf, sw, todo[:, None], np.minimum(j, n - 1)) >= 0) & valid
        hit = below.any(axis=1)
        first[todo[hit]] = block[hit] * _BLOCK + np.argmax(below[hit], axis=1)
        contact[todo[hit]] = True
        miss = todo[~hit]
        maybe[miss, block[~hit]] = False
        todo = miss[maybe[miss].any(axis=1)]
    return first, contact


def fit_fingers(profiles: SectionProfiles, gripper: GripperModel, slope_window_mm: float = 8.0,
                min_observed_share: float = 0.5, sweep_step_deg: float = 0.1) -> FingerFit:
    return fit_fingers_stacked(profiles, 1, gripper, slope_window_mm, min_observed_share, sweep_step_deg)[0]


def fit_fingers_stacked(profiles: SectionProfiles, n_holds: int, gripper: GripperModel,
                        slope_window_mm: float = 8.0, min_observed_share: float = 0.5,
                        sweep_step_deg: float = 0.1) -> list[FingerFit]:
    """fit_fingers for n_holds holds whose profiles are stacked hold after hold (P rows each).

    One pass of array work for all holds of a frame instead of one per hold; every hold's result
    is what fit_fingers gives for it alone.
    """
    half, du = profiles.half, profiles.bin_mm
    n_planes, n_fingers = gripper.n_planes, gripper.finger_count
    plane, side = gripper.finger_plane, gripper.finger_side
    reach_bins = min(half, int(np.ceil(gripper.reach_mm / du)))
    under = profiles.h_smooth_mm[:, half - reach_bins: half + reach_bins + 1].reshape(n_holds, -1)
    top = np.fmax.reduce(under, axis=1)                                          # NaN: nothing seen
    o_height = np.repeat(top + gripper.palm_clearance_mm, n_fingers)           # (H F,)

    out_idx = _outward_index(tuple(plane.tolist()), tuple(side.tolist()), n_planes, half, n_holds)
    # the sweep is the bulk of the work: float32 (1e-6 mm) is ample for where a tip meets the surface
    v_surf = (o_height[:, None] - profiles.h_smooth_mm.ravel()[out_idx]).astype(np.float32)   # (H F, half+1)
    sw = _sweep(gripper.pivot_radius_mm, gripper.pivot_drop_mm, gripper.finger_length_mm, gripper.open_deg,
                gripper.closed_deg, sweep_step_deg, du, half)
    first, contact = _first_contact(v_surf, sw)
    rows = np.arange(len(first))
    prev = np.maximum(first - 1, 0)
    g0, g1 = _gap(v_surf, sw, rows, prev), _gap(v_surf, sw, rows, first)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where((first > 0) & (g1 > g0), -g0 / (g1 - g0), 1.0)
    phi = sw.phi_deg
    phi_c = np.deg2rad(phi[prev] + (phi[first] - phi[prev]) * np.clip(t, 0, 1))
    s_c = gripper.pivot_radius_mm + gripper.finger_length_mm * np.cos(phi_c)
    v_c = gripper.pivot_drop_mm + gripper.finger_length_mm * np.sin(phi_c)

    # Slope: weighted least squares of v against s over the window, from raw bin means. Only the
    # bins that can fall in the window are gathered: a short band around each contact.
    half_window = slope_window_mm / 2
    start = np.ceil((s_c - half_window) / du).astype(np.int64) - 1        # one spare bin each side
    cols = start[:, None] + np.arange(int(2 * half_window / du) + 3)
    s_band = cols * du
    window = (np.abs(s_band - s_c[:, None]) <= half_window) & (cols >= 0) & (cols <= half)
    flat = out_idx[rows[:, None], np.clip(cols, 0, half)]
    covered = profiles.covered.ravel()[flat]
    # observed: the camera measured most of the window, and the contact itself
    share = np.count_nonzero(covered & window, axis=1) / np.maximum(np.count_nonzero(window, axis=1), 1)
    at_contact = profiles.covered.ravel()[out_idx[rows, np.clip(np.rint(s_c / du).astype(np.int64), 0, half)]]
    observed = contact & at_contact & (share >= min_observed_share)
    counts = np.where(observed[:, None], profiles.count_observed.ravel()[flat], profiles.count.ravel()[flat])
    weights = counts * window
    v_pts = np.where(weights > 0, o_height[:, None] - np.nan_to_num(profiles.h_mean_mm.ravel()[flat]), 0.0)
    wsum = weights.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        s_bar = (weights * s_band).sum(axis=1) / wsum
        v_bar = (weights * v_pts).sum(axis=1) / wsum
        ds = s_band - s_bar[:, None]
        wds = weights * ds
        slope = (wds * (v_pts - v_bar[:, None])).sum(axis=1) / (wds * ds).sum(axis=1)
    slope_deg = np.rad2deg(np.arctan(slope))
    u_mm = np.where(contact, np.tile(side, n_holds) * s_c, np.nan)
    v_mm = np.where(contact, v_c, np.nan)
    slope_deg = np.where(contact, slope_deg, np.nan)
    fits = []
    for i in range(n_holds):
        f = slice(i * n_fingers, (i + 1) * n_fingers)
        fits.append(FingerFit(contact=contact[f], u_mm=u_mm[f], v_mm=v_mm[f], slope_deg=slope_deg[f],
                              observed=observed[f], top_relief_mm=float(top[i])))
    return fits
