"""The rig file format: which driver plays each role (camera, gauge, servo, limb, operator).

Like a QCoDeS station file: one YAML, validated against a schema that `labrun schema` prints, so an
editor can complete it. `driver: sim` everywhere is the simulated world; real drivers arrive with
their own config blocks (port, baud rate, register map, ...).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SimCamera(Strict):
    driver: Literal["sim"]
    distance_mm: float = Field(450.0, ge=150, le=5000, description="Camera to wall, for scenes it places itself.")
    noise: bool = Field(True, description="D435i depth noise, stereo shadows and speckle.")


class PlaybackCamera(Strict):
    """Frames from files (.npy, 16-bit .png, .bag, .db3) instead of a live camera."""

    driver: Literal["playback"]
    files: list[str] = Field(min_length=1, description="Played in order, then from the start again.")
    intrinsics: tuple[float, float, float, float] | None = Field(None, description="fx, fy, ppx, ppy if no sidecar.")


class SimGauge(Strict):
    driver: Literal["sim"]
    noise_N: float = Field(0.03, ge=0, description="Reading noise, newtons RMS.")
    scatter: float = Field(0.08, ge=0, le=1, description="Trial-to-trial scatter of peak force (share of mean).")


class SimServo(Strict):
    driver: Literal["sim"]


class SimLimb(Strict):
    driver: Literal["sim"]
    lag_s: float = Field(0.1, ge=0, description="First-order lag of the free limb behind its command.")
    compliance_mm: float = Field(0.3, ge=0, description="How far a hooked gripper lets the limb move.")
    vo_noise_mm: float = Field(0.05, ge=0, description="Visual-odometry position noise per frame.")


class ConsoleOperator(Strict):
    driver: Literal["console"] = "console"


class Pose(Strict):
    position_mm: tuple[float, float, float]
    rotation: tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


CameraConfig = Annotated[SimCamera | PlaybackCamera, Field(discriminator="driver")]
GaugeConfig = Annotated[SimGauge, Field(discriminator="driver")]
ServoConfig = Annotated[SimServo, Field(discriminator="driver")]
LimbConfig = Annotated[SimLimb, Field(discriminator="driver")]


class Rig(Strict):
    """A bench: one driver per role; the gripper definition; where the camera sits."""

    name: str = Field(min_length=1)
    description: str | None = None
    gripper: str | None = Field(None, description="Gripper YAML, relative to this file (default: the PSG-10).")
    camera: CameraConfig = SimCamera(driver="sim")
    camera_pose: Pose | None = Field(None, description="Camera-to-world pose; sim scenes place their own.")
    gauge: GaugeConfig = SimGauge(driver="sim")
    servo: ServoConfig = SimServo(driver="sim")
    limb: LimbConfig = SimLimb(driver="sim")
    operator: ConsoleOperator = ConsoleOperator()
    pace_s: float = Field(0.0, ge=0, le=60, description="Simulated rigs: wall-clock seconds each trial takes.")

    @property
    def simulated(self) -> bool:
        return any(getattr(self, role).driver == "sim" for role in ("camera", "gauge", "servo", "limb"))
