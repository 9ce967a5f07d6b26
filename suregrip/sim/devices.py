"""Simulated drivers: the same methods as the real ones, answering from the SimWorld."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from suregrip.devices.interfaces import DepthFrame, GaugeReading, LimbSample
from suregrip.geometry import CameraPose, Intrinsics
from suregrip.sim.calibration import CALIBRATED_INCLINES_DEG, CALIBRATED_PULL_ANGLES_DEG
from suregrip.sim.world import SimWorld


class SimCamera:
    simulated = True

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self._t = 0.0

    @property
    def intrinsics(self) -> Intrinsics:
        return self.world.intr

    @property
    def pose(self) -> CameraPose | None:
        return self.world.scene.pose if self.world.scene is not None else None

    def identify(self) -> str:
        return "simulated D435i (640x480 z16, 1 mm units)"

    def settings(self) -> dict:
        intr = self.world.intr
        return {"driver": "sim", "serial": None, "width": int(intr.width), "height": int(intr.height), "fps": 30,
                "format": "z16", "intrinsics": intr.to_dict(), "depth_units_m": float(intr.depth_units),
                "distance_mm": float(self.world.distance_mm), "noise": self.world.noise is not None}

    def move_to(self, pose: CameraPose) -> None:
        """Put the camera at a camera-to-world pose (a map trial's view): later frames show the scene from there."""
        self.world.render_at(pose)

    def capture(self, n: int) -> list[DepthFrame]:
        frames = []
        for _ in range(n):
            self._t += 1 / 30
            frames.append(DepthFrame(self._t, self.world.depth_frame()))
        return frames

    def close(self) -> None:
        pass


class SimGauge:
    """A force gauge on the simulated bench; stream() is simulated time, not wall time."""

    simulated = True

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self._peak = 0.0

    def identify(self) -> str:
        return "simulated force gauge (calibrated on published means)"

    def settings(self) -> dict:
        return {"driver": "sim", "model": None, "unit": "N", "rate_hz": None,
                "scatter": float(self.world.scatter), "noise_N": float(self.world.gauge_noise_N),
                "calibrated_inclines_deg": list(CALIBRATED_INCLINES_DEG),
                "calibrated_pull_angles_deg": list(CALIBRATED_PULL_ANGLES_DEG), "notes": list(self.world.notes)}

    def zero(self) -> None:
        self._peak = 0.0

    def peak(self) -> float:
        """Highest tension since the last zero (a gauge's peak-capture mode)."""
        return self._peak

    def read(self) -> GaugeReading:
        return GaugeReading(0.0, float(self.world.rng.normal(0, self.world.gauge_noise_N)))

    def stream(self, duration_s: float, rate_hz: float) -> Iterator[GaugeReading]:
        curve = self.world.force_curve()
        t = np.arange(0.0, duration_s, 1.0 / rate_hz)
        f = np.maximum(curve.at(t), 0.0)
        for ti, fi in zip(t, f, strict=True):
            self._peak = max(self._peak, float(fi))
            yield GaugeReading(float(ti), float(fi))

    def close(self) -> None:
        pass


class SimServo:
    simulated = True

    def __init__(self, world: SimWorld) -> None:
        self.world = world

    def identify(self) -> str:
        return "simulated gripper servo"

    def settings(self) -> dict:
        return {"driver": "sim", "ids": None, "position_deg": self.position_deg()}

    def open(self) -> None:
        self.world.gripper_closed = False

    def close_grip(self) -> None:
        self.world.gripper_closed = True

    def position_deg(self) -> float:
        return 0.0 if self.world.gripper_closed else 90.0

    def current_mA(self) -> float:
        return 180.0 if self.world.gripper_closed else 5.0

    def close(self) -> None:
        pass


class SimLimb:
    """A limb that follows its command with a lag when free and stays within a compliance when caught."""

    simulated = True

    def __init__(self, world: SimWorld, lag_s: float = 0.1, compliance_mm: float = 0.3,
                 vo_noise_mm: float = 0.05) -> None:
        self.world, self.lag_s, self.compliance_mm, self.vo_noise_mm = world, lag_s, compliance_mm, vo_noise_mm
        self._pose = np.zeros(3)                   # where the tool is, from where the run's first move began

    def identify(self) -> str:
        return "simulated limb with hand-eye visual odometry"

    def settings(self) -> dict:
        return {"driver": "sim", "ids": None, "lag_s": self.lag_s, "compliance_mm": self.compliance_mm,
                "vo_noise_mm": self.vo_noise_mm, "pose_mm": [float(x) for x in self._pose]}

    def caught(self) -> bool:
        case = str(self.world.condition.get("case", ""))
        return case in ("grasp_success", "release_fail")

    def move_straight(self, move_mm: np.ndarray, duration_s: float, rate_hz: float) -> Iterator[LimbSample]:
        rng = self.world.rng
        move = np.asarray(move_mm, float)
        t = np.arange(0.0, duration_s + 1e-9, 1.0 / rate_hz)
        cmd = np.outer(np.clip(t / duration_s, 0, 1), move)
        if self.caught():
            length = np.linalg.norm(move)
            reach = np.minimum(np.linalg.norm(cmd, axis=1), self.compliance_mm)
            actual = np.outer(reach / max(length, 1e-9), move)
        else:
            alpha = 1.0 - np.exp(-(1.0 / rate_hz) / max(self.lag_s, 1e-6))
            actual = np.zeros_like(cmd)
            for i in range(1, len(t)):          # first-order lag: a recursion over time, not pixels
                actual[i] = actual[i - 1] + alpha * (cmd[i] - actual[i - 1])
        sigma = self.vo_noise_mm * (1.0 + rng.uniform(0.0, 1.0, len(t)))
        vo = actual + rng.normal(0.0, 1.0, actual.shape) * sigma[:, None]
        start = np.array(self._pose, float)
        for i in range(len(t)):
            self._pose = start + actual[i]
            self.world.limb_offset_mm = self._pose     # a hand-eye camera rides along
            yield LimbSample(float(t[i]), cmd[i], vo[i], float(sigma[i] ** 2))

    def pose_mm(self) -> np.ndarray:
        """Position of the end effector relative to where its first move began (moves add up, as a real limb's do)."""
        return np.array(self._pose, float)

    def close(self) -> None:
        pass
