"""Grasp metrics: which fingers qualify, the grasp rating GR (eq. 10), f_u and the verdict."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suregrip.errors import InputError
from suregrip.gripper.model import GripperModel


class ThresholdError(InputError):
    """A threshold out of its range; `field` names it, so a caller can name its own flag or key instead."""

    def __init__(self, field: str, value: object, rule: str) -> None:
        self.field, self.value, self.rule = field, value, rule
        super().__init__(f"thresholds: {field} = {value} {rule}")


@dataclass(frozen=True)
class Thresholds:
    """Suitability rule; the defaults are the paper's until the reporter derives new ones."""

    theta_s_min_deg: float = 60.0
    GR_min: float = 0.4
    f_u_min: int = 2
    require_observed: bool = True   # a contact the camera did not see is a guess; it never qualifies

    def __post_init__(self) -> None:
        # `not (lo <= x <= hi)` also refuses NaN
        if not 0 < self.theta_s_min_deg <= 90:
            raise ThresholdError("theta_s_min_deg", self.theta_s_min_deg,
                                 "must lie in (0, 90] degrees (a contact slope; the paper's is 60)")
        if not 0 <= self.GR_min <= 1:
            raise ThresholdError("GR_min", self.GR_min,
                                 "must lie in [0, 1] (a share of the fingers; the paper's is 0.4)")
        if isinstance(self.f_u_min, bool) or not float(self.f_u_min).is_integer() or self.f_u_min < 0:
            raise ThresholdError("f_u_min", self.f_u_min,
                                 "must be a whole number >= 0 (a count of upper fingers; the paper's is 2)")

    def check_for(self, gripper: GripperModel) -> None:
        """Refuse an f_u_min that no grasp of this gripper can reach (more than its upper fingers)."""
        n_upper = int(np.count_nonzero(gripper.is_upper))
        if self.f_u_min > n_upper:
            raise ThresholdError("f_u_min", self.f_u_min,
                                 f"is more than the gripper's {n_upper} upper fingers: give 0 to {n_upper}")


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
