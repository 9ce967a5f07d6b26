"""Fit the gripper to the sections of one handhold: where each spine tip lands, and the slope there.

The centre O sits palm_clearance_mm above the highest point under the gripper. Each tip sweeps its
arc about the pivot as the finger closes; the contact is the first point of the sweep that meets
the surface (an arc-polyline intersection, refined linearly between sweep samples). The slope is a
weighted line fit over slope_window_mm of section around the contact, measured points only when
there are enough of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from suregrip.gripper.model import GripperModel
from suregrip.gripper.sweep import Sweep, first_contact, sweep
from suregrip.gripper.window_fit import window_slopes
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


@lru_cache(maxsize=64)
def _sides(side: tuple[int, ...], n_holds: int) -> np.ndarray:
    """finger_side repeated for n_holds stacked holds (read-only, cached)."""
    out = np.tile(np.asarray(side), n_holds)
    out.flags.writeable = False
    return out


_PER_GRIPPER: dict[tuple, tuple] = {}


def _per_gripper(gripper: GripperModel, key: tuple, make):
    """make() once per gripper and key, the gripper looked up by identity: frame after frame the same
    frozen GripperModel comes back, and hashing it costs more than the lookup."""
    full = (id(gripper), *key)
    hit = _PER_GRIPPER.get(full)
    if hit is not None and hit[0] is gripper:
        return hit[1]
    if len(_PER_GRIPPER) > 64:
        _PER_GRIPPER.clear()
    value = make()
    _PER_GRIPPER[full] = (gripper, value)   # the model is kept alive with its entry, so its id stays its own
    return value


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
              ) -> tuple[np.ndarray, np.ndarray, Sweep, np.ndarray, tuple[tuple[int, int, int, int], ...]]:
    """(outward row start, outward row step, sweep, finger sides, finger runs) for a gripper. Outward
    row i * F + f reads bin k of its profile at flat index row_start + row_step * k of the stacked
    (n_holds * P, 2 half + 1) profiles."""
    side = tuple(gripper.finger_side.tolist())
    plane = tuple(gripper.finger_plane.tolist())
    sw = _per_gripper(gripper, ("sweep", step_deg, du, half), lambda: sweep(gripper, step_deg, du, half))
    return (*_outward_rows(plane, side, gripper.n_planes, half, n_holds), sw, _sides(side, n_holds),
            _finger_runs(plane, side))


@lru_cache(maxsize=16)
def _band_steps(n_band: int) -> np.ndarray:
    """(n_band, 1) offsets of the band bins from the first window bin: one spare bin before it."""
    k = (np.arange(n_band) - 1)[:, None]
    k.flags.writeable = False
    return k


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


@dataclass(frozen=True)
class _Contacts:
    """Where each finger row's tip first meets its outward profile."""

    contact: np.ndarray      # (rows,) bool
    s_mm: np.ndarray         # (rows,) outward distance of the contact from O
    v_mm: np.ndarray         # (rows,) downward position of the contact


@dataclass(frozen=True)
class _Window:
    """The fit window around each contact: a short band of bins down the first axis (bins x rows)."""

    flat: np.ndarray         # (n_band, rows) flat index of each bin in the stacked profiles
    s_mm: np.ndarray         # (n_band, rows) outward position of each bin
    inside: np.ndarray       # (n_band, rows) bool: the bin lies in the window (and in the profile)


def _tops(profiles: SectionProfiles, n_holds: int, gripper: GripperModel) -> tuple[np.ndarray, np.ndarray]:
    """Per hold the highest smoothed relief within the gripper's reach (NaN: nothing seen), and the
    height of O above the wall, palm_clearance_mm above it, as (n_holds, 1)."""
    half, du = profiles.half, profiles.bin_mm
    reach_bins = min(half, math.ceil(gripper.reach_mm / du))
    smooth = profiles.h_smooth_mm.reshape(n_holds, -1, profiles.h_smooth_mm.shape[1])
    top = np.fmax.reduce(smooth[:, :, half - reach_bins: half + reach_bins + 1], axis=(1, 2))
    return top, np.add(top, gripper.palm_clearance_mm)[:, None]


def _contacts(profiles: SectionProfiles, n_holds: int, gripper: GripperModel, o_height: np.ndarray,
              sw: Sweep, runs: tuple[tuple[int, int, int, int], ...]) -> _Contacts:
    """Each tip's sweep against the surface below O along its finger's side of its plane."""
    half, n_fingers = profiles.half, gripper.finger_count
    smooth = profiles.h_smooth_mm.reshape(n_holds, -1, profiles.h_smooth_mm.shape[1])
    # the sweep is the bulk of the work: float32 (1e-6 mm) is ample for where a tip meets the surface.
    # Each run of fingers reads the bins the sweep reaches on its planes outward as one strided
    # slice, written straight as float32 (the float64 difference rounded once, as .astype would)
    b0, b1 = half + sw.bin0, half + sw.bin0 + sw.n_bins
    r0, r1 = half - sw.bin0, half - sw.bin0 - sw.n_bins
    v_surf = np.empty((n_holds, n_fingers, sw.n_bins), np.float32)
    o_rows = o_height[:, :, None]
    for f0, f1, p0, side in runs:
        p = slice(p0, p0 + f1 - f0)
        outward = smooth[:, p, b0:b1] if side > 0 else smooth[:, p, r0: r1 if r1 >= 0 else None: -1]
        np.subtract(o_rows, outward, out=v_surf[:, f0:f1, : sw.n_bins], casting="same_kind")
    first, contact, (g0, g1) = first_contact(v_surf.reshape(n_holds * n_fingers, -1), sw)
    # the contact between the sample before (g0 < 0) and the first in (g1 >= 0): t in (0, 1]; 1 when
    # the sweep starts in the surface (g0 NaN) and in rows without contact (whose t is not used)
    t = np.ones_like(g0)
    np.divide(g0, np.subtract(g0, g1), out=t, where=g1 > g0)      # -g0 / (g1 - g0)
    phi_from, phi_step = sw.phi_from.take(first, axis=1)
    phi_c = np.deg2rad(phi_from + phi_step * t)
    s_c = gripper.pivot_radius_mm + gripper.finger_length_mm * np.cos(phi_c)
    v_c = gripper.pivot_drop_mm + gripper.finger_length_mm * np.sin(phi_c)
    return _Contacts(contact, s_c, v_c)


def _fit_window(s_c: np.ndarray, half: int, du: float, slope_window_mm: float, row_start: np.ndarray,
                row_step: np.ndarray) -> _Window:
    """The bins within slope_window_mm / 2 of each contact (and one spare bin each side)."""
    half_window = slope_window_mm / 2
    start = np.ceil((s_c - half_window) / du)
    n_band = int(2 * half_window / du) + 3
    cols = _band_steps(n_band) + start.astype(np.int64)
    s_band = cols * du
    inside = (np.abs(s_band - s_c) <= half_window) & (cols >= 0) & (cols <= half)
    flat = np.clip(cols, 0, half) * row_step + row_start
    return _Window(flat, s_band, inside)


def _observed(profiles: SectionProfiles, win: _Window, hit: _Contacts, min_observed_share: float,
              row_start: np.ndarray, row_step: np.ndarray) -> np.ndarray:
    """Whether the camera measured most of the window on each side of the contact, and the contact
    itself. One side is not enough: next to a shadow (a flank the hold hides from the camera) the
    window's measured half is the hold's top or the wall beyond, whose slope is not the flank's."""
    covered_flat = profiles.covered.ravel()
    covered = covered_flat.take(win.flat) & win.inside
    inner = (win.s_mm < hit.s_mm) & win.inside
    outer = (win.s_mm > hit.s_mm) & win.inside
    share = np.minimum(_share(covered, inner), _share(covered, outer))
    at = np.clip(np.rint(hit.s_mm / profiles.bin_mm).astype(np.int64), 0, profiles.half) * row_step + row_start
    return hit.contact & covered_flat.take(at) & (share >= min_observed_share)


def _window_slope(profiles: SectionProfiles, win: _Window, hit: _Contacts, observed: np.ndarray,
                  o_height: np.ndarray) -> np.ndarray:
    """Slope (dv/ds) at each contact (window_fit.window_slopes) from raw bin means, weighted by the
    measured counts where observed (nearly every row), all counts elsewhere."""
    n_band, n_rows = win.flat.shape
    n_holds = o_height.shape[0]
    weights = profiles.count_observed.ravel().take(win.flat)
    others = (~observed).nonzero()[0]
    if others.size:
        weights[:, others] = profiles.count.ravel().take(win.flat[:, others])
    weights *= win.inside
    # weights > 0 only where a bin holds points, so the mean is finite wherever it is used
    by_hold = (n_band, n_holds, n_rows // n_holds)
    v_pts = (o_height - profiles.h_mean_mm.ravel().take(win.flat).reshape(by_hold)).reshape(n_band, n_rows)
    v_pts[weights <= 0] = 0.0
    return window_slopes(np.ascontiguousarray(weights, np.float64), win.s_mm.astype(np.float64), v_pts, hit.s_mm)


def _fit(profiles: SectionProfiles, n_holds: int, gripper: GripperModel, slope_window_mm: float,
         min_observed_share: float, sweep_step_deg: float) -> tuple[FingerFit, np.ndarray]:
    """The stages of fit_fingers_arrays: tops, contacts, fit windows, observed, slopes."""
    half, du = profiles.half, profiles.bin_mm
    row_start, row_step, sw, sides, runs = _geometry(gripper, half, du, n_holds, sweep_step_deg)
    top, o_height = _tops(profiles, n_holds, gripper)
    hit = _contacts(profiles, n_holds, gripper, o_height, sw, runs)
    win = _fit_window(hit.s_mm, half, du, slope_window_mm, row_start, row_step)
    observed = _observed(profiles, win, hit, min_observed_share, row_start, row_step)
    slope_deg = np.rad2deg(np.arctan(_window_slope(profiles, win, hit, observed, o_height)))
    u_mm, v_mm = hit.s_mm * sides, hit.v_mm.copy()
    for x in (u_mm, v_mm, slope_deg):
        x[~hit.contact] = np.nan
    observed &= np.isfinite(slope_deg)   # a slope the measured points could not fix is not observed
    slope_deg[~observed] = np.nan         # a contact the camera did not see has no measured slope
    return FingerFit(hit.contact, u_mm, v_mm, slope_deg, observed, float("nan")), top
