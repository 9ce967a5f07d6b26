"""Camera intrinsics and poses shared by every layer (RealSense conventions, millimetres)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from suregrip.errors import InputError

#: camera-to-world rotation of a camera square to the wall, upright (docs/contracts.md §3)
SQUARE_TO_WALL = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a depth stream; depth_units is metres per raw z16 count."""

    width: int
    height: int
    fx: float
    fy: float
    ppx: float
    ppy: float
    depth_units: float = 0.001

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "ppx", "ppy", "depth_units"):
            value = getattr(self, name)
            if not np.isfinite(value):
                raise InputError(f"intrinsics: {name} = {value} is not a finite number")
        if self.width < 8 or self.height < 8:
            raise InputError(f"intrinsics: image size {self.width}x{self.height} is too small")
        if self.fx <= 0 or self.fy <= 0:
            raise InputError(f"intrinsics: focal lengths must be positive (fx={self.fx}, fy={self.fy})")
        if not (0 <= self.ppx <= self.width and 0 <= self.ppy <= self.height):
            raise InputError(
                f"intrinsics: principal point ({self.ppx}, {self.ppy}) lies outside the "
                f"{self.width}x{self.height} image; give ppx, ppy in pixels"
            )
        if not (1e-6 <= self.depth_units <= 0.1):
            raise InputError(
                f"intrinsics: depth_units = {self.depth_units} m per count is implausible "
                "(RealSense default is 0.001)"
            )

    @property
    def depth_scale_mm(self) -> float:
        """Millimetres per raw depth count."""
        return self.depth_units * 1000.0

    def to_dict(self) -> dict:
        return {
            "width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy,
            "ppx": self.ppx, "ppy": self.ppy, "depth_units": self.depth_units,
        }

    @classmethod
    def d435i_640x480(cls) -> Intrinsics:
        """Typical D435i depth intrinsics at 640x480 (one unit's rs-enumerate-devices -c)."""
        return cls(640, 480, 384.2, 384.2, 319.5, 236.4, 0.001)


@dataclass(frozen=True)
class CameraPose:
    """Camera-to-world pose: l_h = position_mm + rotation @ h_c (paper eq. 11)."""

    rotation: np.ndarray = field(default_factory=lambda: SQUARE_TO_WALL.copy())
    position_mm: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        rot = np.asarray(self.rotation, dtype=float)
        pos = np.asarray(self.position_mm, dtype=float).reshape(-1)
        if rot.shape != (3, 3) or not np.all(np.isfinite(rot)):
            raise InputError("camera pose: rotation must be a finite 3x3 matrix")
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise InputError("camera pose: position_mm must be three finite numbers")
        if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-3) or np.linalg.det(rot) < 0:
            raise InputError("camera pose: rotation is not a proper rotation matrix (R R^T = I, det R = +1)")
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "position_mm", pos)

    def to_world(self, points_camera_mm: np.ndarray) -> np.ndarray:
        return np.asarray(points_camera_mm) @ self.rotation.T + self.position_mm

    def to_camera(self, points_world_mm: np.ndarray) -> np.ndarray:
        return (np.asarray(points_world_mm) - self.position_mm) @ self.rotation

    def to_dict(self) -> dict:
        return {"position_mm": self.position_mm.tolist(), "rotation": self.rotation.tolist()}

    @classmethod
    def from_dict(cls, data: dict) -> CameraPose:
        try:
            return cls(rotation=np.asarray(data["rotation"], float), position_mm=np.asarray(data["position_mm"], float))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"camera pose: expected {{'position_mm': [x, y, z], 'rotation': 3x3}} ({exc})") from None

    @classmethod
    def square_to_wall(cls, x_mm: float, y_mm: float, distance_mm: float, roll_deg: float = 0.0) -> CameraPose:
        """A camera facing the wall from distance_mm, rolled about its optical axis by roll_deg."""
        r = np.deg2rad(roll_deg)
        roll = np.array([[np.cos(r), -np.sin(r), 0.0], [np.sin(r), np.cos(r), 0.0], [0.0, 0.0, 1.0]])
        return cls(rotation=SQUARE_TO_WALL @ roll, position_mm=np.array([x_mm, y_mm, distance_mm]))


def deproject(u: np.ndarray, v: np.ndarray, z_mm: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """Pinhole deprojection (paper eqs. 7-8), camera frame, stacked on the last axis."""
    x = (u - intr.ppx) * z_mm / intr.fx
    y = (v - intr.ppy) * z_mm / intr.fy
    return np.stack([x, y, z_mm], axis=-1)


def project(points_camera_mm: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """Pinhole projection to pixel coordinates (u, v)."""
    p = np.asarray(points_camera_mm, dtype=float)
    return np.stack([p[..., 0] / p[..., 2] * intr.fx + intr.ppx, p[..., 1] / p[..., 2] * intr.fy + intr.ppy], -1)


def look_at(eye_mm, target_mm, up=(0.0, 1.0, 0.0)) -> CameraPose:
    """Camera-to-world pose of a camera at eye_mm looking at target_mm, image up along world `up`."""
    eye = np.asarray(eye_mm, float)
    fwd = np.asarray(target_mm, float) - eye
    if np.linalg.norm(fwd) < 1e-9:
        raise InputError("look_at: eye and target coincide")
    fwd /= np.linalg.norm(fwd)
    down = -np.asarray(up, float)
    down = down - (down @ fwd) * fwd
    if np.linalg.norm(down) < 1e-9:
        raise InputError("look_at: up is parallel to the viewing direction")
    down /= np.linalg.norm(down)
    right = np.cross(down, fwd)
    return CameraPose(np.stack([right, down, fwd], axis=1), eye)
