"""`labrun rig check`: connect every device of a rig, ask who it is and take one reading (docs/contracts.md §4.6).

Each role is checked on its own, so one unplugged gauge does not hide whether the camera answers.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from suregrip.errors import SureGripError
from suregrip.runner.bench import ROLES, build_device, close_quietly, device_source, make_world


@dataclass
class DeviceCheck:
    role: str
    driver: str
    ok: bool
    identity: str | None = None
    reading: dict = field(default_factory=dict)
    error: str | None = None
    source: str | None = None       # measured | peer | simulated (Bench.identities), when it answered


def _reading(role: str, device) -> dict:
    if role == "camera":
        frame = device.capture(1)[0]
        intr = device.intrinsics
        depth = np.asarray(frame.depth)
        return {"width": int(intr.width), "height": int(intr.height), "fx": round(float(intr.fx), 3),
                "fy": round(float(intr.fy), 3), "ppx": round(float(intr.ppx), 3), "ppy": round(float(intr.ppy), 3),
                "depth_units_m": float(intr.depth_units),
                "valid_share": round(float(np.count_nonzero(depth)) / max(depth.size, 1), 4)}
    if role == "gauge":
        return {"force_N": round(float(device.read().force_N), 4), "unit": "N (tension positive)"}
    if role == "servo":
        out: dict = {}
        if hasattr(device, "position_pulses"):      # the rig file gives its positions in pulses
            out["position_pulses"] = int(device.position_pulses())
        out["position_deg"] = round(float(device.position_deg()), 2)
        out["current_mA"] = round(float(device.current_mA()), 1)
        return out
    out = {"pose_mm": [round(float(x), 3) for x in np.asarray(device.pose_mm(), float)]}
    if hasattr(device, "joint_pulses"):             # the rig file's zero_position is in pulses
        out["joint_pulses"] = device.joint_pulses()
    return out


def check_device(role: str, rig, world) -> DeviceCheck:
    driver = getattr(rig.model, role).driver
    device = None
    try:
        device = build_device(role, rig, world)
        identity = device.identify()
        return DeviceCheck(role, driver, True, identity, _reading(role, device), source=device_source(device, identity))
    except SureGripError as exc:
        return DeviceCheck(role, driver, False, error=str(exc))
    except Exception as exc:  # noqa: BLE001 - a driver bug must still end as one line per device
        return DeviceCheck(role, driver, False, error=f"{role} {driver}: {type(exc).__name__}: {exc}")
    finally:
        close_quietly(device)


def check_rig(rig, seed: int = 0) -> dict:
    """The §4.6 JSON document: rig name, simulated flag, one entry per role."""
    world = make_world(rig, seed)
    devices = [asdict(check_device(role, rig, world)) for role in ROLES]
    return {"rig": rig.model.name, "simulated": rig.model.simulated, "devices": devices}
