"""What the runner needs from each role, shaped for real hardware: timestamps, timeouts, typed errors.

Drivers need not inherit from anything: a class that has these methods plays the role
(typing.Protocol, as in Bluesky's protocols.py).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from suregrip.errors import SureGripError
from suregrip.geometry import CameraPose, Intrinsics

#: the token every SureGrip peer (suregrip/sim/peers) puts in its identity reply; no real device sends it
PEER_TOKEN = "suregrip-peer"
_PEER_TOKEN_RE = re.compile(r"(?<![\w/.-])suregrip-peer(?![\w/.-])", re.IGNORECASE)


def is_peer_identity(identity: str) -> bool:
    """Whether a device identity string comes from a SureGrip protocol peer (it carries `suregrip-peer`)."""
    return _PEER_TOKEN_RE.search(str(identity)) is not None


class DeviceError(SureGripError):
    """A device did not answer, answered nonsense, or reported a fault; names device, port and cause."""

    def __init__(self, device: str, port: str | None, cause: str) -> None:
        self.device, self.port, self.cause = device, port, cause
        where = f" on {port}" if port else ""
        super().__init__(f"{device}{where}: {cause}")


@dataclass(frozen=True)
class GaugeReading:
    t_s: float
    force_N: float          # positive tension, whatever the gauge's sign or unit


@dataclass(frozen=True)
class DepthFrame:
    t_s: float
    depth: np.ndarray       # z16 counts


@dataclass(frozen=True)
class LimbSample:
    t_s: float
    commanded_mm: np.ndarray      # forward-kinematics position of the commanded end effector
    odometry_mm: np.ndarray       # hand-eye visual-odometry position
    odometry_var_mm2: float       # variance of that position


@runtime_checkable
class Camera(Protocol):
    intrinsics: Intrinsics
    pose: CameraPose | None

    def identify(self) -> str: ...
    def capture(self, n: int) -> list[DepthFrame]: ...
    def close(self) -> None: ...


@runtime_checkable
class Gauge(Protocol):
    def identify(self) -> str: ...
    def zero(self) -> None: ...
    def read(self) -> GaugeReading: ...
    def stream(self, duration_s: float, rate_hz: float) -> Iterator[GaugeReading]: ...
    def peak(self) -> float: ...
    def close(self) -> None: ...


@runtime_checkable
class Servo(Protocol):
    def identify(self) -> str: ...
    def open(self) -> None: ...
    def close_grip(self) -> None: ...
    def position_deg(self) -> float: ...
    def current_mA(self) -> float: ...
    def close(self) -> None: ...


@runtime_checkable
class Limb(Protocol):
    def identify(self) -> str: ...
    def move_straight(self, move_mm: np.ndarray, duration_s: float, rate_hz: float) -> Iterator[LimbSample]: ...
    def pose_mm(self) -> np.ndarray: ...
    def close(self) -> None: ...


@runtime_checkable
class Operator(Protocol):
    def prompt(self, text: str) -> str: ...
    def confirm(self, text: str) -> bool: ...
    def note(self, text: str) -> None: ...
