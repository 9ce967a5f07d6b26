"""Fit the gripper to the sections of one handhold: where each spine tip lands, and the slope there.

The centre O sits palm_clearance_mm above the highest point under the gripper. Each tip sweeps its
arc about the pivot as the finger closes; the contact is the first point of the sweep that meets
the surface (an arc-polyline intersection, refined linearly between sweep samples). The slope is a
weighted line fit over slope_window_mm of section around the contact, measured points only when
there are enough of them.
"""

from __future__ import annotations

from dataclasses import dataclass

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


def _outward(profile: np.ndarray, half: int, n_planes: int, plane: np.ndarray, side: np.ndarray) -> np.ndarray:
    """Per finger, the profile from O outward along that finger's side of its plane."""
    plus = profile[:, half:]
    minus = profile[:, half::-1]
    return np.where((side > 0)[:, None], plus[plane], minus[plane])


def fit_fingers(profiles: SectionProfiles, gripper: GripperModel, slope_window_mm: float = 8.0,
                min_observed_share: float = 0.5, sweep_step_deg: float = 0.1) -> FingerFit:
    half, du = profiles.half, profiles.bin_mm
    plane, side = gripper.finger_plane, gripper.finger_side
    reach_bins = min(half, int(np.ceil(gripper.reach_mm / du)))
    under = profiles.h_smooth_mm[:, half - reach_bins: half + reach_bins + 1]
    top = float(np.nanmax(under)) if np.isfinite(under).any() else float("nan")
    o_height = top + gripper.palm_clearance_mm

    h = _outward(profiles.h_smooth_mm, half, gripper.n_planes, plane, side)     # (F, half+1)
    v_surf = o_height - h
    s_tip, v_tip, phi = gripper.tip_path(sweep_step_deg)
    pos = np.clip(s_tip / du, 0, half)
    i0 = np.minimum(np.floor(pos).astype(np.int64), half - 1)
    frac = pos - i0
    vs = v_surf[:, i0] * (1 - frac) + v_surf[:, i0 + 1] * frac                  # (F, S)
    gap = v_tip[None, :] - vs                                                    # >= 0: tip in the surface
    below = gap >= 0
    contact = below.any(axis=1)
    first = np.argmax(below, axis=1)
    prev = np.maximum(first - 1, 0)
    rows = np.arange(len(first))
    g0, g1 = gap[rows, prev], gap[rows, first]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where((first > 0) & (g1 > g0), -g0 / (g1 - g0), 1.0)
    phi_c = np.deg2rad(phi[prev] + (phi[first] - phi[prev]) * np.clip(t, 0, 1))
    s_c = gripper.pivot_radius_mm + gripper.finger_length_mm * np.cos(phi_c)
    v_c = gripper.pivot_drop_mm + gripper.finger_length_mm * np.sin(phi_c)

    # Slope: weighted least squares of v against s over the window, from raw bin means.
    s_axis = np.arange(half + 1) * du
    mean = _outward(profiles.h_mean_mm, half, gripper.n_planes, plane, side)
    n_all = _outward(profiles.count.astype(np.float64), half, gripper.n_planes, plane, side)
    n_obs = _outward(profiles.count_observed, half, gripper.n_planes, plane, side)
    covered = _outward(profiles.covered, half, gripper.n_planes, plane, side)
    window = np.abs(s_axis[None, :] - s_c[:, None]) <= slope_window_mm / 2
    # observed: the camera measured most of the window, and the contact itself
    share = (covered & window).sum(axis=1) / np.maximum(window.sum(axis=1), 1)
    at_contact = covered[np.arange(len(s_c)), np.clip(np.rint(s_c / du).astype(np.int64), 0, half)]
    observed = contact & at_contact & (share >= min_observed_share)
    weights = np.where(observed[:, None], n_obs, n_all) * window
    v_pts = np.where(weights > 0, o_height - np.nan_to_num(mean), 0.0)
    wsum = weights.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        s_bar = (weights * s_axis).sum(axis=1) / wsum
        v_bar = (weights * v_pts).sum(axis=1) / wsum
        ds = s_axis[None, :] - s_bar[:, None]
        slope = (weights * ds * (v_pts - v_bar[:, None])).sum(axis=1) / (weights * ds * ds).sum(axis=1)
    slope_deg = np.rad2deg(np.arctan(slope))
    nan = np.full(len(first), np.nan)
    return FingerFit(
        contact=contact,
        u_mm=np.where(contact, side * s_c, nan),
        v_mm=np.where(contact, v_c, nan),
        slope_deg=np.where(contact, slope_deg, nan),
        observed=observed,
        top_relief_mm=top,
    )
