"""Grasp metrics: which fingers qualify, the grasp rating GR (eq. 10), f_u and the verdict."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suregrip.gripper.fit import FingerFit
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


def grasp_metrics(fit: FingerFit, gripper: GripperModel, thresholds: Thresholds) -> GraspMetrics:
    steep = np.nan_to_num(fit.slope_deg, nan=-np.inf) >= thresholds.theta_s_min_deg - 1e-9
    qualifies = fit.contact & steep
    if thresholds.require_observed:
        qualifies &= fit.observed
    gr = float(qualifies.sum()) / gripper.finger_count
    f_u = int((qualifies & gripper.is_upper).sum())
    suitable = gr >= thresholds.GR_min - 1e-9 and f_u >= thresholds.f_u_min
    return GraspMetrics(qualifies, gr, f_u, bool(suitable))
