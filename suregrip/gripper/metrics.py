"""Grasp metrics: which fingers qualify, the grasp rating GR (eq. 10), f_u and the verdict."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suregrip.gripper.model import GripperModel


@dataclass(frozen=True)
class Thresholds:
    """Suitability rule; the defaults are the paper's until the reporter derives new ones."""

    theta_s_min_deg: float = 60.0
    GR_min: float = 0.4
    f_u_min: int = 2
    require_observed: bool = True   # a contact the camera did not see is a guess; it never qualifies


@dataclass(frozen=True)
class GraspMetrics:
    qualifies: np.ndarray   # bool per finger
    GR: float
    f_u: int
    suitable: bool


def grasp_metrics_stacked(contact: np.ndarray, slope_deg: np.ndarray, observed: np.ndarray, n_holds: int,
                          gripper: GripperModel, thresholds: Thresholds) -> list[GraspMetrics]:
    """Qualifying fingers, GR, f_u and verdict of n_holds holds whose per-finger arrays are stacked hold after hold."""
    steep = slope_deg >= thresholds.theta_s_min_deg - 1e-9      # NaN (no contact) compares False
    qualifies = contact & steep
    if thresholds.require_observed:
        qualifies &= observed
    per_hold = qualifies.reshape(n_holds, gripper.finger_count)
    gr = np.count_nonzero(per_hold, axis=1) / gripper.finger_count
    f_u = np.count_nonzero(per_hold & gripper.is_upper, axis=1)
    suitable = (gr >= thresholds.GR_min - 1e-9) & (f_u >= thresholds.f_u_min)
    return [GraspMetrics(per_hold[i], float(gr[i]), int(f_u[i]), bool(suitable[i])) for i in range(n_holds)]
