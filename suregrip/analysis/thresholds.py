"""Threshold derivation from the tables (pure: numbers and DataFrames in, values out).

Each rule here is the one the papers apply by eye, made explicit so that new data re-derives it:
F_p,min = m g / n_support, F* = SF F_p,min, θ_s,min from Table I, GR_min and f_u,min from Table II,
W_th^grasp and W_th^release from the extremes of W_n per grip-state case.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass

import numpy as np
import pandas as pd

#: the paper's inputs (Sec. V-A): XCLIMBER, 5.5 kg, lunar gravity, three supporting limbs
DEFAULT_INPUTS = {"robot_mass_kg": 5.5, "gravity_m_s2": 1.62, "supporting_limbs": 3, "safety_factor": 2.5}
#: tolerance for comparing ratios such as GR = n_f / n_t, which are exact only on paper
EPS = 1e-9


def f_p_min_N(robot_mass_kg: float, gravity_m_s2: float, supporting_limbs: float) -> float:
    """Static equilibrium: the body weight shared by the limbs that hold it."""
    return robot_mass_kg * gravity_m_s2 / supporting_limbs


# θ_s,min ----------------------------------------------------------------------------------------

def weakest_by_incline(cells: pd.DataFrame) -> pd.DataFrame:
    """Per inclination the pull angle with the lowest mean F_p (the direction that decides), sorted by θ_s.

    `cells` has columns surface_incline_deg, pull_angle_deg, mean_N (one row per Table I cell).
    """
    c = cells.dropna(subset=["mean_N"]).sort_values(["surface_incline_deg", "mean_N", "pull_angle_deg"])
    w = c.groupby("surface_incline_deg", sort=True).first().reset_index()
    return w[["surface_incline_deg", "pull_angle_deg", "mean_N"]].rename(
        columns={"pull_angle_deg": "weakest_pull_angle_deg", "mean_N": "weakest_mean_N"})


def theta_s_min_deg(weakest: pd.DataFrame, target_force_N: float) -> float | None:
    """The smallest tested inclination whose weakest pull angle still holds F* on average."""
    ok = weakest[weakest["weakest_mean_N"] >= target_force_N - EPS]
    return None if ok.empty else float(ok["surface_incline_deg"].iloc[0])


# GR_min and f_u,min -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Rule:
    """'GR ≥ gr_min and f_u ≥ f_u_min' and how well it sorts the finger sets."""

    gr_min: float | None
    f_u_min: float | None
    separates: bool
    false_accepts: int = 0       # sets accepted whose mean F_p is below F*
    false_rejects: int = 0       # sets rejected whose mean F_p reaches F*
    n_holding: int = 0           # sets whose mean F_p reaches F*
    n_sets: int = 0

    @property
    def errors(self) -> int:
        return self.false_accepts + self.false_rejects


def _accepts(gr: np.ndarray, fu: np.ndarray, g: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Acceptance of every set (columns) by every candidate rule (rows)."""
    return (gr[None, :] >= g[:, None] - EPS) & (fu[None, :] >= u[:, None] - EPS)


def gr_fu_rule(gr: np.ndarray, f_u: np.ndarray, mean_N: np.ndarray, target_force_N: float) -> Rule:
    """The tightest rule accepting every set that holds F* and rejecting every other; else the fewest errors.

    The tightest accepting rule is the corner (lowest GR, lowest f_u) of the holding sets: any rule that
    accepts them all lies at or below it and so accepts at least what the corner accepts. If the corner
    accepts a set that does not hold, no rule separates them, and every candidate rule (thresholds at the
    observed values, or above all of them) is scored: fewest errors, then fewest false accepts (accepting a
    weak hold is the dangerous mistake), then the tighter rule.
    """
    gr = np.asarray(gr, dtype=float)
    fu = np.asarray(f_u, dtype=float)
    holds = np.asarray(mean_N, dtype=float) >= target_force_N - EPS
    n, k = len(gr), int(holds.sum())
    if n == 0 or k == 0:
        return Rule(None, None, False, 0, 0, k, n)
    g0, u0 = float(gr[holds].min()), float(fu[holds].min())
    acc = _accepts(gr, fu, np.array([g0]), np.array([u0]))[0]
    fa = int((acc & ~holds).sum())
    if fa == 0:
        return Rule(g0, u0, True, 0, 0, k, n)
    g_cand = np.unique(np.concatenate([gr, [gr.max() + 0.1]]))
    u_cand = np.unique(np.concatenate([fu, [fu.max() + 1.0]]))
    gg, uu = (a.ravel() for a in np.meshgrid(g_cand, u_cand, indexing="ij"))
    acc = _accepts(gr, fu, gg, uu)
    false_acc = (acc & ~holds[None, :]).sum(axis=1)
    false_rej = (~acc & holds[None, :]).sum(axis=1)
    order = np.lexsort((-uu, -gg, false_acc, false_acc + false_rej))
    best = order[0]
    return Rule(float(gg[best]), float(uu[best]), False, int(false_acc[best]), int(false_rej[best]), k, n)


# W_th -------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Gap:
    """A threshold between two groups of W: below it `low`, above it `high`."""

    value: float | None
    low: float | None           # the highest W of the group that must lie below the threshold
    high: float | None          # the lowest W of the group that must lie above it
    margin: float | None        # distance from the threshold to either group; negative: they overlap
    overlap: bool


def w_gap(below: pd.Series, above: pd.Series) -> Gap:
    """Midpoint of the gap between max(below) and min(above); overlap when there is no gap."""
    b = pd.to_numeric(below, errors="coerce").dropna()
    a = pd.to_numeric(above, errors="coerce").dropna()
    lo = float(b.max()) if len(b) else None
    hi = float(a.min()) if len(a) else None
    if lo is None or hi is None:
        return Gap(None, lo, hi, None, False)
    margin = (hi - lo) / 2.0
    if hi <= lo:
        return Gap(None, lo, hi, margin, True)
    return Gap((lo + hi) / 2.0, lo, hi, margin, False)


# safety-factor ranges ---------------------------------------------------------------------------

def sf_range(breaks_N: np.ndarray, value_at: Callable[[float], Hashable], target_force_N: float,
             f_p_min: float) -> tuple[float, float]:
    """The safety factors SF for which value_at(SF F_p,min) equals its value at the current F*.

    The values change only where F* crosses one of `breaks_N` (a set "holds" when its mean F_p ≥ F*), so
    the value is constant on each interval (b_i, b_i+1]; the range returned is (lo, hi] in units of SF.
    """
    b = np.unique(np.asarray(breaks_N, dtype=float)[np.isfinite(breaks_N)])
    b = b[b > 0]
    edges = np.concatenate([[0.0], b, [math.inf]])
    reps = [float(hi) if math.isfinite(hi) else float(lo) * 2.0 + 1.0 for lo, hi in zip(edges[:-1], edges[1:],
                                                                                       strict=True)]
    values = [value_at(r) for r in reps]
    i = int(np.searchsorted(b, target_force_N - EPS, side="left"))   # interval (edges[i], edges[i+1]]
    current = value_at(target_force_N)
    lo_i = i
    while lo_i > 0 and values[lo_i - 1] == current:
        lo_i -= 1
    hi_i = i
    while hi_i < len(values) - 1 and values[hi_i + 1] == current:
        hi_i += 1
    return float(edges[lo_i]) / f_p_min, float(edges[hi_i + 1]) / f_p_min
