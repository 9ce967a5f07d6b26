"""Geometry and mechanics of a radial passive spine gripper (paper 000, Sec. III-A, Fig. 2)."""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator


class SpringModel(BaseModel):
    """Eq. (1): F_g = n k (l_s - l_o) l_h / l_r. The paper gives no values; these are placeholders."""

    model_config = ConfigDict(extra="forbid")
    n_springs: int = Field(2, ge=1)
    stiffness_N_mm: float = Field(0.25, gt=0)
    stretched_mm: float = Field(22.0, gt=0)
    unstretched_mm: float = Field(14.0, gt=0)
    lever_arm_mm: float = Field(12.0, gt=0)


class GripperModel(BaseModel):
    """A gripper with n fingers arranged radially; finger k and k+n/2 share one section plane.

    Section frame: u along the section from the centre O (mm), v downward from O into the surface.
    Each spine tip moves on a circle of radius finger_length_mm about its pivot (u = ±pivot_radius_mm,
    v = pivot_drop_mm); closing sweeps the tip from open_deg to closed_deg (0° = pointing outward,
    90° = pointing straight down at the wall).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str = "PSG-10"
    finger_count: int = Field(10, ge=2)
    first_finger_deg: float = 18.0
    upper_fingers: tuple[int, ...] = (1, 2, 3, 4, 5)
    pivot_radius_mm: float = Field(30.0, gt=0)
    pivot_drop_mm: float = 0.0
    finger_length_mm: float = Field(47.41, gt=0)
    open_deg: float = 0.0
    closed_deg: float = 120.0
    palm_clearance_mm: float = Field(3.5, ge=0)
    spine_angle_deg: float = Field(18.0, ge=0, lt=90)
    friction_coefficient: float = Field(1.15, gt=0)
    spring: SpringModel = SpringModel()

    @model_validator(mode="after")
    def _check(self) -> GripperModel:
        if self.finger_count % 2:
            raise ValueError(f"finger_count must be even (fingers pair across the centre), got {self.finger_count}")
        bad = [f for f in self.upper_fingers if not 1 <= f <= self.finger_count]
        if bad:
            raise ValueError(f"upper_fingers {bad} are outside 1..{self.finger_count}")
        if not self.open_deg < self.closed_deg:
            raise ValueError(f"open_deg ({self.open_deg}) must be below closed_deg ({self.closed_deg})")
        return self

    @property
    def n_planes(self) -> int:
        return self.finger_count // 2

    @cached_property
    def finger_angles_deg(self) -> np.ndarray:
        """Direction of each finger in the wall frame, counter-clockwise from +x (wall right)."""
        return (self.first_finger_deg + np.arange(self.finger_count) * 360.0 / self.finger_count) % 360.0

    @cached_property
    def plane_angles_deg(self) -> np.ndarray:
        """One section plane per opposing pair; its +u side holds finger i+1, its -u side finger i+1+n/2."""
        return self.finger_angles_deg[: self.n_planes]

    @cached_property
    def finger_plane(self) -> np.ndarray:
        """Plane index of each finger (0-based)."""
        return np.arange(self.finger_count) % self.n_planes

    @cached_property
    def finger_side(self) -> np.ndarray:
        """+1 when the finger lies on the +u side of its plane, -1 otherwise."""
        return np.where(np.arange(self.finger_count) < self.n_planes, 1, -1)

    @cached_property
    def is_upper(self) -> np.ndarray:
        return np.isin(np.arange(1, self.finger_count + 1), self.upper_fingers)

    @property
    def reach_mm(self) -> float:
        """Furthest a spine tip gets from the axis: the radius of wall the fit needs to see."""
        return self.pivot_radius_mm + self.finger_length_mm

    @property
    def grip_force_N(self) -> float:
        s = self.spring
        return s.n_springs * s.stiffness_N_mm * (s.stretched_mm - s.unstretched_mm) * s.lever_arm_mm / (
            self.finger_length_mm
        )

    @property
    def theta_s_min_theory_deg(self) -> float:
        """Eqs. (2)-(4) solved for the minimum slope that holds: alpha + atan(1/mu_s) (docs/contracts.md §5)."""
        return self.spine_angle_deg + math.degrees(math.atan(1.0 / self.friction_coefficient))

    def tip_path(self, step_deg: float = 0.1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Spine-tip positions (outward s, downward v) over the closing sweep, and the sweep angles."""
        phi = np.deg2rad(np.arange(self.open_deg, self.closed_deg + step_deg / 2, step_deg))
        s = self.pivot_radius_mm + self.finger_length_mm * np.cos(phi)
        v = self.pivot_drop_mm + self.finger_length_mm * np.sin(phi)
        return s, v, np.rad2deg(phi)
