"""Grip-state evaluation of paper 001: R_n (eq. 1) and its inverse-variance moving average W_n (eq. 2).

W near 1 means the end effector did not follow the command (the spines are hooked); near 0 that it
moved freely (docs/contracts.md §5: follow the thresholds, not the paper's sentence). Batch functions for stored
trials and per-sample streaming classes (`WStream`, `GripStateMonitor`) for live use give the same numbers.

Rules made explicit here (the paper leaves them open):

- Velocity: backward difference to the latest earlier sample at least `baseline_s` old (within
  `TIME_TOL_S`, so that 30 Hz timestamps such as k/30 do not flip between 6 and 7 frames by rounding).
- R_n when |V_des| is near 0: NaN, "no evidence". Below `min_speed_mm_s` the command asks the limb to stay
  still, and a hooked and a free gripper then look alike; the ratio would only amplify odometry noise
  (and after clipping to 1 bias W towards "hooked"). W skips NaN samples. R is never inf.
- W_n: the window is the last `window` samples; samples with NaN R or NaN σ² take no part, so W is the
  weighted mean of the valid R among them, NaN when there is none.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from suregrip.errors import InputError

#: slack when comparing timestamps with t - baseline_s: far above float rounding, far below a frame period
TIME_TOL_S = 1e-9
#: commanded speed below which R_n carries no evidence (the protocol moves 20 mm in 5 s, i.e. 4 mm/s)
MIN_SPEED_MM_S = 1.0


# validation -------------------------------------------------------------------------------------

def _first_bad(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask.reshape(len(mask), -1).any(axis=1))[0])


def _check_times(t_s: np.ndarray, field: str) -> np.ndarray:
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1:
        raise InputError(f"{field}: timestamps must be a 1-D array, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        i = _first_bad(~np.isfinite(t))
        raise InputError(f"{field}[{i}] = {t[i]}: timestamps must be finite numbers")
    d = np.diff(t)
    if np.any(d <= 0):
        i = _first_bad(d <= 0) + 1
        what = "duplicate" if d[i - 1] == 0 else "unsorted"
        raise InputError(f"{field}[{i}] = {t[i]!r} after {t[i - 1]!r}: {what} timestamps; they must be strictly "
                         f"increasing")
    return t


def _check_positions(pos_mm: np.ndarray, n: int, field: str) -> np.ndarray:
    p = np.asarray(pos_mm, dtype=float)
    if p.ndim == 1:
        p = p[:, None]
    if p.ndim != 2 or len(p) != n:
        raise InputError(f"{field}: expected {n} positions (one per timestamp, shape ({n}, 3)), got shape "
                         f"{np.shape(pos_mm)}")
    if not np.all(np.isfinite(p)):
        i = _first_bad(~np.isfinite(p))
        raise InputError(f"{field}[{i}] = {p[i].tolist()}: positions must be finite (NaN or inf: drop the sample "
                         f"or fix the tracker)")
    return p


def _check_variance(var_mm2: np.ndarray, n: int, dims: int, field: str, allow_zero: bool) -> np.ndarray:
    v = np.asarray(var_mm2, dtype=float)
    if v.ndim == 0:
        v = np.full(n, float(v))
    if v.shape not in ((n,), (n, dims)):
        raise InputError(f"{field}: expected shape ({n},) or ({n}, {dims}), got {v.shape}")
    bad = ~np.isfinite(v) | ((v < 0) if allow_zero else (v <= 0))
    if np.any(bad):
        i = _first_bad(bad)
        need = "non-negative" if allow_zero else "positive"
        raise InputError(f"{field}[{i}] = {np.ravel(v[i]).tolist()}: variance must be a finite {need} number (mm²)")
    return v


def _check_positive(value: float, field: str) -> float:
    x = float(value)
    if not (math.isfinite(x) and x > 0):
        raise InputError(f"{field} = {value!r}: must be a positive number")
    return x


def _check_window(window: int) -> int:
    if isinstance(window, bool) or int(window) != window or window < 1:
        raise InputError(f"window = {window!r}: must be a whole number of samples ≥ 1")
    return int(window)


# batch ------------------------------------------------------------------------------------------

def _velocity(t: np.ndarray, p: np.ndarray, baseline_s: float, var: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    j = np.searchsorted(t, t - baseline_s + TIME_TOL_S, side="right") - 1
    good = j >= 0
    jj = np.clip(j, 0, None)
    dt = np.where(good, t - t[jj], np.nan)
    with np.errstate(invalid="ignore"):
        v = np.where(good[:, None], (p - p[jj]) / dt[:, None], np.nan)
        dt2 = dt**2 if var.ndim == 1 else (dt**2)[:, None]
        good_v = good if var.ndim == 1 else good[:, None]
        v_var = np.where(good_v, (var + var[jj]) / dt2, np.nan)
    return v, v_var


def velocity_from_positions(t_s: np.ndarray, pos_mm: np.ndarray, baseline_s: float = 0.2,
                            var_mm2: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Backward difference over baseline_s: at 30 Hz one frame of a 1-2 cm/s move is under the VO noise.

    v_n = (p_n - p_j) / (t_n - t_j) with j the latest sample with t_j ≤ t_n - baseline_s (+ TIME_TOL_S).
    Returns velocity (n, d) in mm/s (NaN until a full baseline has passed) and its variance per axis,
    (var_n + var_j) / dt², carried from the position variances (shape of var_mm2; zeros if None).
    """
    t = _check_times(t_s, "t_s")
    p = _check_positions(pos_mm, len(t), "pos_mm")
    b = _check_positive(baseline_s, "baseline_s")
    var = np.zeros(len(t)) if var_mm2 is None else _check_variance(var_mm2, len(t), p.shape[1], "var_mm2", True)
    return _velocity(t, p, b, var)


def r_n(v_des: np.ndarray, v_vo: np.ndarray, min_speed_mm_s: float = MIN_SPEED_MM_S) -> np.ndarray:
    """R_n = |V_des - V_vo| / |V_des| clipped to [0, 1] (eq. 1); NaN (no evidence) where |V_des| < min_speed_mm_s.

    NaN velocities (before the first full baseline) give NaN. Clipping: R > 1 means the limb moved against
    or far beyond the command, which is "does not match" as much as R = 1.
    """
    vd = np.asarray(v_des, float)
    vv = np.asarray(v_vo, float)
    vd = vd.reshape(len(vd), -1) if vd.ndim else vd.reshape(1, 1)
    vv = vv.reshape(len(vv), -1) if vv.ndim else vv.reshape(1, 1)
    if vd.shape != vv.shape:
        raise InputError(f"v_des {vd.shape} and v_vo {vv.shape}: velocities must have the same shape")
    m = _check_positive(min_speed_mm_s, "min_speed_mm_s")
    speed = np.linalg.norm(vd, axis=1)
    slow = ~(speed >= m)                       # also NaN speed
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.linalg.norm(vd - vv, axis=1) / np.where(slow, 1.0, speed)
    return np.where(slow | np.isnan(r), np.nan, np.clip(r, 0.0, 1.0))


def _weights(r: np.ndarray, s2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(1/σ², R/σ²) per sample, both 0 where R or σ² is NaN (or σ² is inf: no information)."""
    ok = np.isfinite(r) & np.isfinite(s2)
    w = np.where(ok, 1.0 / np.where(ok, s2, 1.0), 0.0)
    return w, np.where(ok, w * np.where(ok, r, 0.0), 0.0)


def w_n(r: np.ndarray, sigma2: np.ndarray, window: int) -> np.ndarray:
    """W_n = Σ σ⁻² R / Σ σ⁻² over the last `window` samples (eq. 2); NaN R or σ² are skipped.

    Each window is summed directly (n × window, vectorised), not as a difference of cumulative sums, which
    loses digits once a large weight has passed; NaN where no sample of the window is valid.
    """
    r = np.asarray(r, float)
    s2 = np.asarray(sigma2, float)
    if r.ndim != 1 or s2.shape != r.shape:
        raise InputError(f"r {r.shape} and sigma2 {s2.shape}: expected two 1-D arrays of the same length")
    n_win = _check_window(window)
    if np.any(s2 <= 0):
        i = _first_bad(s2 <= 0)
        raise InputError(f"sigma2[{i}] = {s2[i]}: odometry variance must be positive")
    with np.errstate(over="ignore"):
        w, wr = _weights(r, s2)
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(wr))):
        i = _first_bad(~(np.isfinite(w) & np.isfinite(wr)))
        raise InputError(f"r[{i}] = {r[i]}, sigma2[{i}] = {s2[i]}: the weight 1/σ² or R/σ² overflows")
    pad = np.zeros(n_win - 1)
    den = np.lib.stride_tricks.sliding_window_view(np.concatenate([pad, w]), n_win).sum(axis=1)
    num = np.lib.stride_tricks.sliding_window_view(np.concatenate([pad, wr]), n_win).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


@dataclass(frozen=True)
class TrialSeries:
    """One grip-state trial, sample by sample: what docs/contracts.md §4.4 stores, and W's steady extremes."""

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
                   baseline_s: float, window: int, min_speed_mm_s: float = MIN_SPEED_MM_S) -> TrialSeries:
    """Positions of a straight-line move (commanded and seen) → R_n, W_n and W's extremes after one window.

    odometry_var_mm2 is the position variance of the odometry per sample (n,) or per axis (n, d); the
    commanded positions are exact. W is NaN wherever R is (no evidence at that sample). The first `window`
    finite values of W average a part-filled window and are left out of the extremes (classify's `settle`).
    """
    t = _check_times(t_s, "t_s")
    des = _check_positions(desired_mm, len(t), "desired_mm")
    odo = _check_positions(odometry_mm, len(t), "odometry_mm")
    if des.shape != odo.shape:
        raise InputError(f"desired_mm {des.shape} and odometry_mm {odo.shape}: positions must have the same shape")
    var = _check_variance(odometry_var_mm2, len(t), odo.shape[1], "odometry_var_mm2", False)
    b = _check_positive(baseline_s, "baseline_s")
    n_win = _check_window(window)
    v_des, _ = _velocity(t, des, b, np.zeros(len(t)))
    v_vo, v_var = _velocity(t, odo, b, var)
    sigma2 = v_var if v_var.ndim == 1 else v_var.mean(axis=1)
    r = r_n(v_des, v_vo, min_speed_mm_s)
    w = np.where(np.isfinite(r), w_n(r, sigma2, n_win), np.nan)
    finite = w[np.isfinite(w)]
    if not len(finite):
        raise InputError("no sample of the move has both a commanded speed and an odometry velocity")
    steady = finite[n_win:] if len(finite) > n_win else finite
    return TrialSeries(t, np.linalg.norm(v_des, axis=1), np.linalg.norm(v_vo, axis=1), sigma2, r, w,
                       float(np.min(steady)), float(np.max(steady)))


# streaming --------------------------------------------------------------------------------------

class _ExactSum:
    """A running sum that is exact under add and subtract (Shewchuk's non-overlapping partials, as math.fsum).

    Subtracting the value that leaves a ring buffer cancels it exactly, so the sum never drifts however long
    the stream; the number of partials is bounded by the float exponent range (in practice 1-3), so each
    update is constant work.
    """

    __slots__ = ("_p",)

    def __init__(self) -> None:
        self._p: list[float] = []

    def add(self, x: float) -> None:
        p = self._p
        i = 0
        for y in p:
            if abs(x) < abs(y):
                x, y = y, x
            hi = x + y
            lo = y - (hi - x)
            if lo:
                p[i] = lo
                i += 1
            x = hi
        p[i:] = [x] if x or not i else []

    def value(self) -> float:
        return math.fsum(self._p)


class WStream:
    """W_n one sample at a time: a ring buffer of the last `window` weights and exact running sums.

    Gives what `w_n` gives for the same R and σ² (to rounding, ~1e-15), in constant work per sample.
    """

    def __init__(self, window: int) -> None:
        self.window = _check_window(window)
        self._w = [0.0] * self.window
        self._wr = [0.0] * self.window
        self._i = 0
        self._den = _ExactSum()
        self._num = _ExactSum()

    def update(self, r: float, sigma2: float) -> float:
        """Push R_n and σ²_n (NaN: no evidence); return W_n, NaN while the window holds no valid sample."""
        s2 = float(sigma2)
        if s2 <= 0:
            raise InputError(f"sigma2 = {sigma2!r}: odometry variance must be positive")
        r = float(r)
        ok = math.isfinite(r) and math.isfinite(s2)
        w_new = 1.0 / s2 if ok else 0.0             # the same float operations as _weights
        wr_new = w_new * r if ok else 0.0
        if not (math.isfinite(w_new) and math.isfinite(wr_new)):
            raise InputError(f"r = {r!r}, sigma2 = {sigma2!r}: the weight 1/σ² or R/σ² overflows")
        i = self._i
        self._den.add(-self._w[i])
        self._num.add(-self._wr[i])
        self._den.add(w_new)
        self._num.add(wr_new)
        self._w[i], self._wr[i] = w_new, wr_new
        self._i = (i + 1) % self.window
        den = self._den.value()
        return self._num.value() / den if den > 0 else math.nan


@dataclass(frozen=True)
class MonitorSample:
    """One sample of a live trial: the row evaluate_trial would store for it."""

    t_s: float
    v_des_mm_s: float
    v_vo_mm_s: float
    sigma2: float
    R: float
    W: float


class GripStateMonitor:
    """Live R_n and W_n from (t, commanded position, odometry position, odometry variance), one sample at a time.

    Same rules as `evaluate_trial` (backward difference over baseline_s, NaN R below min_speed, W NaN where
    R is), so a live trial shows the W its stored samples will have. Constant work per sample: the baseline
    buffer holds about baseline_s of samples and old ones leave it for good.
    """

    def __init__(self, baseline_s: float, window: int, min_speed_mm_s: float = MIN_SPEED_MM_S) -> None:
        self.baseline_s = _check_positive(baseline_s, "baseline_s")
        self.min_speed_mm_s = _check_positive(min_speed_mm_s, "min_speed_mm_s")
        self._w = WStream(window)
        self._past: deque[tuple[float, np.ndarray, np.ndarray, float]] = deque()
        self._last_t = -math.inf
        self._dims: int | None = None
        self.n = 0

    def update(self, t_s: float, desired_mm: np.ndarray, odometry_mm: np.ndarray,
               odometry_var_mm2: float) -> MonitorSample:
        t = float(t_s)
        if not math.isfinite(t):
            raise InputError(f"t_s = {t_s!r} (sample {self.n}): timestamps must be finite numbers")
        if t <= self._last_t:
            what = "duplicate" if t == self._last_t else "unsorted"
            raise InputError(f"t_s = {t!r} after {self._last_t!r} (sample {self.n}): {what} timestamps; they must "
                             f"be strictly increasing")
        des = np.asarray(desired_mm, float).ravel()
        odo = np.asarray(odometry_mm, float).ravel()
        for name, p in (("desired_mm", des), ("odometry_mm", odo)):
            if self._dims is not None and p.shape != (self._dims,) or p.size == 0:
                raise InputError(f"{name} (sample {self.n}): expected {self._dims or 'd ≥ 1'} coordinates, "
                                 f"got shape {p.shape}")
            if not np.all(np.isfinite(p)):
                raise InputError(f"{name} (sample {self.n}) = {p.tolist()}: positions must be finite")
        if des.shape != odo.shape:
            raise InputError(f"desired_mm {des.shape} and odometry_mm {odo.shape} (sample {self.n}): positions "
                             f"must have the same shape")
        var_a = np.asarray(odometry_var_mm2, float).ravel()
        if var_a.shape not in ((1,), odo.shape) or not np.all(np.isfinite(var_a) & (var_a > 0)):
            raise InputError(f"odometry_var_mm2 (sample {self.n}) = {var_a.tolist()}: variance must be a finite "
                             f"positive number (mm²), one or one per axis")
        var = float(var_a.mean()) if var_a.size > 1 else float(var_a[0])
        self._dims = des.size
        self._last_t = t
        self.n += 1

        cut = t - self.baseline_s + TIME_TOL_S
        past = self._past
        while len(past) >= 2 and past[1][0] <= cut:
            past.popleft()
        r, sigma2, v_des, v_vo = math.nan, math.nan, math.nan, math.nan
        if past and past[0][0] <= cut:
            t0, des0, odo0, var0 = past[0]
            dt = t - t0
            vd = (des - des0) / dt
            vv = (odo - odo0) / dt
            v_des, v_vo = float(np.linalg.norm(vd)), float(np.linalg.norm(vv))
            sigma2 = (var + var0) / dt**2
            r = float(r_n(vd[None, :], vv[None, :], self.min_speed_mm_s)[0])
        past.append((t, des, odo, var))
        w = self._w.update(r, sigma2 if math.isfinite(sigma2) else 1.0)
        return MonitorSample(t, v_des, v_vo, sigma2, r, w if math.isfinite(r) else math.nan)
