"""Grip-state evaluation of paper 001: R_n (eq. 1) and its inverse-variance moving average W_n (eq. 2).

W near 1 means the end effector did not follow the command (the spines are hooked); near 0 that it
moved freely (DESIGN.md §5: follow the thresholds, not the paper's sentence).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suregrip.errors import InputError


def velocity_from_positions(t_s: np.ndarray, pos_mm: np.ndarray, baseline_s: float = 0.2,
                            var_mm2: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Backward difference over baseline_s: at 30 Hz one frame of a 1-2 cm/s move is under the VO noise.

    Returns velocity (n, 3) in mm/s (NaN until a full baseline has passed) and its variance per axis,
    (var_now + var_then) / dt^2, carried through from the position variances.
    """
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(pos_mm, dtype=float).reshape(len(t), -1)
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        raise InputError("timestamps must be strictly increasing")
    j = np.searchsorted(t, t - baseline_s, side="right") - 1
    ok = j >= 0
    jj = np.clip(j, 0, None)
    dt = t - t[jj]
    good = ok & (dt > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(good[:, None], (p - p[jj]) / dt[:, None], np.nan)
        var = np.zeros(len(t)) if var_mm2 is None else np.asarray(var_mm2, float)
        v_var = np.where(good, (var + var[jj]) / dt**2, np.nan)
    return v, v_var


def r_n(v_des: np.ndarray, v_vo: np.ndarray, min_speed_mm_s: float = 1.0) -> np.ndarray:
    """|V_des - V_vo| / |V_des| clipped to [0, 1]; NaN where the command is slower than min_speed_mm_s."""
    vd = np.asarray(v_des, float).reshape(len(v_des), -1)
    vv = np.asarray(v_vo, float).reshape(len(v_vo), -1)
    speed = np.linalg.norm(vd, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.linalg.norm(vd - vv, axis=1) / speed
    return np.where(speed >= min_speed_mm_s, np.clip(r, 0.0, 1.0), np.nan)


def w_n(r: np.ndarray, sigma2: np.ndarray, window: int) -> np.ndarray:
    """Inverse-variance weighted mean of the last `window` values of R (NaN R or σ² are skipped)."""
    r = np.asarray(r, float)
    s2 = np.asarray(sigma2, float)
    if np.any(s2[np.isfinite(s2)] <= 0):
        raise InputError("odometry variance sigma2 must be positive")
    w = np.where(np.isfinite(r) & np.isfinite(s2), 1.0 / np.where(s2 > 0, s2, 1.0), 0.0)
    wr = np.where(w > 0, w * np.nan_to_num(r), 0.0)
    cw = np.concatenate([[0.0], np.cumsum(w)])
    cr = np.concatenate([[0.0], np.cumsum(wr)])
    hi = np.arange(1, len(r) + 1)
    lo = np.maximum(hi - window, 0)
    num, den = cr[hi] - cr[lo], cw[hi] - cw[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)


@dataclass(frozen=True)
class TrialSeries:
    """One grip-state trial, sample by sample: what DESIGN.md §4.4 stores, and W's steady extremes."""

    t_s: np.ndarray
    v_des_mm_s: np.ndarray        # |V_des| per sample
    v_vo_mm_s: np.ndarray         # |V_vo| per sample
    sigma2: np.ndarray            # variance of V_vo (mean over axes), the weight of eq. 2
    R: np.ndarray
    W: np.ndarray
    W_min: float
    W_max: float

    def frame(self) -> dict[str, np.ndarray]:
        return {"t_s": self.t_s, "v_des_mm_s": self.v_des_mm_s, "v_vo_mm_s": self.v_vo_mm_s,
                "sigma2": self.sigma2, "R": self.R, "W": self.W}


def evaluate_trial(t_s: np.ndarray, desired_mm: np.ndarray, odometry_mm: np.ndarray, odometry_var_mm2: np.ndarray,
                   baseline_s: float, window: int) -> TrialSeries:
    """Positions of a straight-line move (commanded and seen) → R_n, W_n and W's extremes after one window.

    The first `window` values of W average over a part-filled window and are left out of the extremes.
    """
    t = np.asarray(t_s, float)
    v_des, _ = velocity_from_positions(t, np.asarray(desired_mm, float), baseline_s)
    v_vo, v_var = velocity_from_positions(t, np.asarray(odometry_mm, float), baseline_s,
                                          np.asarray(odometry_var_mm2, float))
    r = r_n(v_des, v_vo)
    sigma2 = np.where(np.isfinite(v_var), v_var, np.nan)
    w = w_n(r, np.where(np.isfinite(sigma2), sigma2, 1.0), window)
    w = np.where(np.isfinite(r), w, np.nan)
    finite = w[np.isfinite(w)]
    if not len(finite):
        raise InputError("no sample of the move has both a commanded speed and an odometry velocity")
    steady = finite[window:] if len(finite) > window else finite
    return TrialSeries(t, np.linalg.norm(v_des, axis=1), np.linalg.norm(v_vo, axis=1), sigma2, r, w,
                       float(np.min(steady)), float(np.max(steady)))
