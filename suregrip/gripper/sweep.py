"""A spine tip's closing sweep against the surface: where it first meets a section profile.

The tip path (GripperModel.tip_path) is sampled against the profile's bins once per gripper and bin
size (`Sweep`: each sample's bin, interpolation weights and tip height); `first_contact` then finds,
per finger row, the first sample whose tip is in the surface, walking the sweep in order (compiled,
stopping at the contact). `first_contact_numpy` is its plain twin: every sample of every row, then
the first one in the surface; the tests hold the two to the same samples and gaps.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numba import njit

from suregrip.gripper.model import GripperModel


@dataclass(frozen=True)
class Sweep:
    """The closing sweep of a tip sampled against profile bins: fixed per gripper, bin size and length.

    The sweep only reads bins bin0 .. bin0 + n_bins - 1 of the outward profile (bin indices below
    are relative to bin0). Sample j's tip lies between bins tip_bin[j] and tip_bin[j] + 1, with
    weights tip_rest[j] = 1 - frac and tip_frac[j] = frac; tip_v[j] is its downward position.
    """

    phi_deg: np.ndarray    # (S,) sweep angle
    bin0: int              # first bin the sweep reads
    n_bins: int            # bins read from bin0 on
    tip_bin: np.ndarray    # (S,) int64
    tip_rest: np.ndarray   # (S,) float32
    tip_frac: np.ndarray   # (S,) float32
    tip_v: np.ndarray      # (S,) float32
    # the contact angle between sample j - 1 and j is phi_from[j] + phi_step[j] * t
    phi_from: np.ndarray   # (2, S): phi_deg[max(j - 1, 0)] and phi_deg[j] - that


def sweep(gripper: GripperModel, step_deg: float, du: float, half: int) -> Sweep:
    """The gripper's tip path (GripperModel.tip_path) and its interpolation weights against bins of du."""
    s_tip, v_tip, phi_deg = gripper.tip_path(step_deg)
    pos = np.clip(s_tip / du, 0, half)
    i0 = np.minimum(np.floor(pos).astype(np.int64), half - 1)
    frac = pos - i0
    n = len(phi_deg)
    bin0 = int(i0.min())
    i0 = i0 - bin0
    phi_prev = phi_deg[np.maximum(np.arange(n) - 1, 0)]
    sw = Sweep(phi_deg, bin0, int(i0.max()) + 2, i0, (1 - frac).astype(np.float32), frac.astype(np.float32),
               v_tip.astype(np.float32), np.stack([phi_prev, phi_deg - phi_prev]))
    for a in dataclasses.astuple(sw):
        if isinstance(a, np.ndarray):
            a.flags.writeable = False
    return sw


@njit(cache=True, nogil=True)
def _first_contact(v_surf: np.ndarray, tip_bin: np.ndarray, rest: np.ndarray, frac: np.ndarray,
                   tip_v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """first_contact's loop: per row the sweep in order, the surface under the tip interpolated in
    float32, until the tip is in it."""
    n_rows = v_surf.shape[0]
    first = np.zeros(n_rows, np.int64)
    contact = np.zeros(n_rows, np.bool_)
    gaps = np.zeros((2, n_rows), np.float32)
    for r in range(n_rows):
        before = np.float32(np.nan)            # sample 0 has none before it
        for j in range(tip_bin.size):
            b = tip_bin[j]
            gap = tip_v[j] - (v_surf[r, b] * rest[j] + v_surf[r, b + 1] * frac[j])
            if gap >= 0:
                first[r], contact[r] = j, True
                gaps[0, r], gaps[1, r] = before, gap
                break
            before = gap
    return first, contact, gaps


def first_contact(v_surf: np.ndarray, sw: Sweep) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per finger row of v_surf ((rows, >= n_bins) float32: the surface's downward position under O in
    the sweep's bins, NaN where unknown), the first sweep sample whose tip is in the surface, whether
    there is one, and the tip's height above the surface (>= 0: in it) at the sample before it (NaN
    for sample 0) and at it, (2, rows). Rows without a contact get sample 0 and zero gaps."""
    return _first_contact(np.ascontiguousarray(v_surf, np.float32), sw.tip_bin, sw.tip_rest, sw.tip_frac,
                          sw.tip_v)


def first_contact_numpy(v_surf: np.ndarray, sw: Sweep) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """first_contact with every sample of every row evaluated (rows without contact as there)."""
    surface = v_surf[:, sw.tip_bin] * sw.tip_rest + v_surf[:, sw.tip_bin + 1] * sw.tip_frac
    gap = sw.tip_v - surface
    with np.errstate(invalid="ignore"):
        inside = gap >= 0
    contact = inside.any(axis=1)
    first = np.where(contact, inside.argmax(axis=1), 0)
    rows = np.arange(len(v_surf))
    at = np.where(contact, gap[rows, first], np.float32(0))
    before = np.where(first > 0, gap[rows, np.maximum(first - 1, 0)], np.float32(np.nan))
    before = np.where(contact, before, np.float32(0))
    return first, contact, np.stack([before, at]).astype(np.float32)
