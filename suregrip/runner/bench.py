"""Build the devices a rig file names: sim roles share one SimWorld, real drivers get their config block.

A real driver's config fields (all but `driver`) are its constructor's keyword arguments, so the
rig file, `labrun schema` and the driver stay in step. Driver modules are imported only when a rig
names them: a laptop without pyrealsense2 can still run the simulated bench.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from suregrip.devices.interfaces import DeviceError, is_peer_identity
from suregrip.devices.operator import ConsoleOperator
from suregrip.errors import SureGripError
from suregrip.geometry import CameraPose
from suregrip.sim.world import SimWorld

ROLES = ("camera", "gauge", "servo", "limb")

#: (role, driver) -> "module:Class" of the real drivers
DRIVERS: dict[tuple[str, str], str] = {
    ("camera", "realsense"): "suregrip.devices.realsense_camera:RealSenseCamera",
    ("gauge", "mark10"): "suregrip.devices.mark10:Mark10Gauge",
    ("gauge", "imada"): "suregrip.devices.imada:ImadaGauge",
    ("gauge", "modbus"): "suregrip.devices.modbus_gauge:ModbusGauge",
    ("servo", "dynamixel"): "suregrip.devices.dynamixel:DynamixelServo",
    ("limb", "dynamixel"): "suregrip.devices.dynamixel_limb:DynamixelLimb",
}


@dataclass
class Bench:
    camera: object
    gauge: object
    servo: object
    limb: object
    operator: ConsoleOperator
    world: SimWorld | None

    def identities(self) -> dict[str, dict]:
        """Per role `{"identity": str, "source": "measured" | "peer" | "simulated", **settings}` (contracts §4.3).

        `source` is "simulated" for the in-process simulated devices, "peer" when the device's identity
        reply carries the peer token (is_peer_identity), else "measured"; the settings are the driver's
        settings() (gauge model, rate, unit; servo ids and position; camera serial, mode, intrinsics,
        depth units). A device that does not answer gets identity "(did not answer: ...)".
        """
        out: dict[str, dict] = {}
        for role in ROLES:
            device = getattr(self, role)
            try:
                identity = str(device.identify())
            except SureGripError as exc:
                identity = f"(did not answer: {exc})"
            try:
                settings = dict(device.settings()) if hasattr(device, "settings") else {}
            except SureGripError:
                settings = {}
            settings.pop("identity", None)
            settings.pop("source", None)
            out[role] = {"identity": identity, "source": device_source(device, identity), **settings}
        return out

    def close(self) -> None:
        for role in ROLES:
            close_quietly(getattr(self, role, None))


def device_source(device: object, identity: str) -> str:
    """"simulated" (an in-process simulated device), "peer" (its identity carries the peer token) or "measured"."""
    if getattr(device, "simulated", False) is True:
        return "simulated"
    return "peer" if is_peer_identity(identity) else "measured"


def close_quietly(device: object) -> None:
    try:
        if device is not None:
            device.close()
    except Exception:  # noqa: BLE001 - closing must not hide the error that ended the run
        pass


def make_world(rig, seed: int) -> SimWorld | None:
    """The simulated world, when any role of the rig is simulated."""
    from suregrip.sim.noise import D435iNoise

    m = rig.model
    if not m.simulated:
        return None
    cam = m.camera
    return SimWorld(
        seed=seed,
        distance_mm=getattr(cam, "distance_mm", 450.0),
        noise=D435iNoise() if getattr(cam, "noise", True) else None,
        scatter=getattr(m.gauge, "scatter", 0.08),
        gauge_noise_N=getattr(m.gauge, "noise_N", 0.03),
    )


def build_device(role: str, rig, world: SimWorld | None) -> object:
    """One role's device; a driver that cannot connect raises DeviceError naming device and port."""
    from suregrip.sim import devices as sim

    cfg = getattr(rig.model, role)
    if cfg.driver == "sim":
        if role == "camera":
            if cfg.hand_eye:
                from suregrip.sim.hand_eye import SimHandEyeCamera

                return SimHandEyeCamera(world, cfg.hand_eye_distance_mm, cfg.noise)
            return sim.SimCamera(world)
        if role == "gauge":
            return sim.SimGauge(world)
        if role == "servo":
            return sim.SimServo(world)
        return sim.SimLimb(world, cfg.lag_s, cfg.compliance_mm, cfg.vo_noise_mm)
    if role == "camera" and cfg.driver == "playback":
        from suregrip.devices.playback import PlaybackCamera

        device = PlaybackCamera(list(rig.playback_files), cfg.intrinsics)
    else:
        device = driver_class(role, cfg.driver)(**cfg.model_dump(exclude={"driver"}))
    if role == "camera" and rig.model.camera_pose is not None:
        p = rig.model.camera_pose
        device.pose = CameraPose(rotation=p.rotation, position_mm=p.position_mm)
    return device


def driver_class(role: str, driver: str) -> type:
    target = DRIVERS.get((role, driver))
    if target is None:
        raise SureGripError(f"rig: the {role} driver {driver!r} is not available in this version")
    module, name = target.split(":")
    try:
        return getattr(importlib.import_module(module), name)
    except ImportError as exc:
        raise DeviceError(f"{role} {driver}", None, f"its driver cannot be imported ({exc}); "
                          "reinstall with `pip install -e .`") from None


def build_bench(rig, seed: int, assume_yes: bool, console=None) -> Bench:
    """`rig` is a LoadedRig; every driver named `sim` draws on one world seeded with `seed`."""
    world = make_world(rig, seed)
    built: dict[str, object] = {}
    try:
        for role in ROLES:
            built[role] = build_device(role, rig, world)
    except BaseException:
        for device in built.values():
            close_quietly(device)
        raise
    return Bench(**built, operator=ConsoleOperator(assume_yes, console), world=world)
