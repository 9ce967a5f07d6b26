"""`labrun record`: capture frames from a rig's camera into a RealSense recording for later playback.

A live RealSense records through librealsense's own recorder (every stream, as the camera gave it);
any other camera (simulated, playback) is captured and written with the same .db3 layout.
"""

from __future__ import annotations

from pathlib import Path

from suregrip.errors import InputError
from suregrip.runner.bench import build_device, close_quietly, make_world


def record(rig, out: Path, frames: int, seed: int = 0, scene: str | None = None) -> tuple[Path, str]:
    """Write `frames` depth frames of the rig's camera to `out` (.db3, or .bag for non-live cameras)."""
    from suregrip.sim.recording import write_recording

    if frames < 1:
        raise InputError(f"--frames {frames}: record at least one frame")
    world = make_world(rig, seed)
    if scene is not None:
        if rig.model.camera.driver != "sim":
            raise InputError(f"--scene {scene}: only a simulated camera renders scenes; this rig's camera is "
                             f"{rig.model.camera.driver!r}")
        from suregrip.sim.scenes import BUILTIN

        if scene not in BUILTIN:
            raise InputError(f"--scene {scene!r} is not built in; choose one of {', '.join(BUILTIN)}")
        world.scene = BUILTIN[scene](world.distance_mm)
    camera = build_device("camera", rig, world)
    try:
        identity = camera.identify()
        if hasattr(camera, "record"):
            camera.record(out, frames)
        else:
            shots = camera.capture(frames)
            write_recording(out, [f.depth for f in shots], camera.intrinsics)
    finally:
        close_quietly(camera)
    return out, identity
