"""A simulated hand-eye RealSense: colour and depth of the textured hold wall from wherever the limb is.

The camera rides on the limb: each capture renders from the start pose shifted by the limb's actual
displacement (SimWorld.limb_offset_mm, set by SimLimb), so visual odometry on its frames sees what
the limb really did — hooked, it barely moves. Colour is aligned to depth, as `rs.align` gives.
"""

from __future__ import annotations

import numpy as np

from suregrip.devices.interfaces import DepthFrame
from suregrip.geometry import CameraPose, Intrinsics
from suregrip.sim.noise import D435iNoise, to_z16
from suregrip.sim.surface_renderer import SurfaceRenderer, wall_footprint_mm
from suregrip.sim.vo_sequence import VO_NOISE, holds_scene
from suregrip.sim.world import SimWorld

#: how far the limb may wander from the start pose and stay in the rendered wall patch
REACH_MM = 40.0


class SimHandEyeCamera:
    simulated = True

    def __init__(self, world: SimWorld, distance_mm: float = 300.0, noise: bool = True) -> None:
        self.world = world
        self.intrinsics: Intrinsics = world.intr
        scene, centre = holds_scene()
        self.start = CameraPose.square_to_wall(centre[0], centre[1], distance_mm)
        lo, _ = scene.relief_range_mm()
        corners = [CameraPose(self.start.rotation, self.start.position_mm + np.array([dx, dy, 0.0]))
                   for dx in (-REACH_MM, REACH_MM) for dy in (-REACH_MM, REACH_MM)]
        self._renderer = SurfaceRenderer(scene, wall_footprint_mm(self.intrinsics, corners, lo - 1.0, 10.0), None,
                                         self.intrinsics)
        self._noise: D435iNoise | None = VO_NOISE if noise else None
        self._z: np.ndarray | None = None
        self._t = 0.0
        self.last_color: np.ndarray | None = None

    @property
    def pose(self) -> CameraPose:
        """Where the camera is now, camera-to-world (the limb's displacement added to the start)."""
        return CameraPose(self.start.rotation, self.start.position_mm + np.asarray(self.world.limb_offset_mm))

    def identify(self) -> str:
        return "simulated hand-eye D435i (640x480 z16 + colour aligned to depth, textured hold wall)"

    def settings(self) -> dict:
        intr = self.intrinsics
        return {"driver": "sim", "serial": None, "width": int(intr.width), "height": int(intr.height), "fps": 30,
                "format": "z16 + rgb8", "intrinsics": intr.to_dict(), "depth_units_m": float(intr.depth_units),
                "hand_eye": True, "noise": self._noise is not None}

    def capture(self, n: int) -> list[DepthFrame]:
        frames = []
        for _ in range(n):
            self._t += 1 / 30
            z, bgr = self._renderer.render(self.pose, self._z)
            self._z = z
            seed = int(self.world.rng.integers(0, 2**31))
            frames.append(DepthFrame(self._t, to_z16(z, self.intrinsics, self._noise, seed)))
            self.last_color = np.clip(np.rint(bgr), 0, 255).astype(np.uint8)
        return frames

    def close(self) -> None:
        pass
