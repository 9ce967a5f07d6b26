"""Grip-state evaluation of paper 001: R_n (eq. 1) and its inverse-variance moving average W_n (eq. 2).

W near 1 means the end effector did not follow the command (the spines are hooked); near 0 that it
moved freely (DESIGN.md §5: follow the thresholds, not the paper's sentence).
"""

from __future__ import annotations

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
