"""Build the devices a rig file names, all sim roles sharing one SimWorld."""

from __future__ import annotations

from dataclasses import dataclass

from suregrip.devices.operator import ConsoleOperator
from suregrip.sim.world import SimWorld


@dataclass
class Bench:
    camera: object
    gauge: object
    servo: object
    limb: object
    operator: ConsoleOperator
    world: SimWorld | None

    def identities(self) -> dict[str, str]:
        return {role: getattr(self, role).identify() for role in ("camera", "gauge", "servo", "limb")}

    def close(self) -> None:
        for role in ("camera", "gauge", "servo", "limb"):
            try:
                getattr(self, role).close()
            except Exception:  # noqa: BLE001 - closing must not hide the error that ended the run
                pass


def build_bench(rig, seed: int, assume_yes: bool) -> Bench:
    """`rig` is a LoadedRig; every driver named `sim` draws on one world seeded with `seed`."""
    from suregrip.sim.devices import SimCamera, SimGauge, SimLimb, SimServo
    from suregrip.sim.noise import D435iNoise

    m = rig.model
    world = None
    if rig.model.simulated:
        cam = m.camera
        world = SimWorld(
            seed=seed,
            distance_mm=getattr(cam, "distance_mm", 450.0),
            noise=D435iNoise() if getattr(cam, "noise", True) else None,
            scatter=getattr(m.gauge, "scatter", 0.08),
            gauge_noise_N=getattr(m.gauge, "noise_N", 0.03),
        )
    if m.camera.driver == "sim":
        camera = SimCamera(world)
    else:
        from suregrip.devices.playback import PlaybackCamera

        camera = PlaybackCamera(rig.playback_files, m.camera.intrinsics)
    gauge = SimGauge(world)
    servo = SimServo(world)
    limb = SimLimb(world, m.limb.lag_s, m.limb.compliance_mm, m.limb.vo_noise_mm)
    return Bench(camera, gauge, servo, limb, ConsoleOperator(assume_yes), world)
