"""Synthetic textured RGB-D sequences with exact camera poses, for measuring visual odometry.

The frames come from surface_renderer.SurfaceRenderer (a heightfield wall ray-marched with Lipschitz-bounded steps
and warm-started from the previous frame: a 640x480 frame takes ~50 ms, not the 1.3 s of the general ray-caster).
Colour and depth come from the same hit point: colour is aligned to depth.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from suregrip.errors import InputError
from suregrip.geometry import CameraPose, Intrinsics
from suregrip.sim.noise import D435iNoise, to_z16
from suregrip.sim.scene import Scene
from suregrip.sim.surface_renderer import SurfaceRenderer, wall_footprint_mm
from suregrip.sim.texture import WallTexture

#: D435i Min-Z at 640x480 is ~152 mm (hardware.md §C4); noise.py's 280 mm would blank the hold tops
VO_NOISE = D435iNoise(min_z_mm=155.0)


def rotation_about(axis: np.ndarray, angle_deg: float) -> np.ndarray:
    """Rodrigues rotation matrix about a (not necessarily unit) axis."""
    a = np.asarray(axis, float)
    n = np.linalg.norm(a)
    if n == 0 or angle_deg == 0:
        return np.eye(3)
    rvec = (a / n * np.deg2rad(angle_deg)).reshape(3, 1)
    return cv2.Rodrigues(rvec)[0]


@dataclass
class VOSequence:
    """Frames and truth: bgr (n, H, W, 3) uint8 aligned to depth (n, H, W) uint16, poses camera→world."""

    intr: Intrinsics
    fps: int
    t_s: np.ndarray
    poses: list[CameraPose]
    bgr: np.ndarray
    depth: np.ndarray
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.poses)

    @property
    def positions_mm(self) -> np.ndarray:
        return np.array([p.position_mm for p in self.poses])


def holds_scene() -> tuple[Scene, tuple[float, float]]:
    """The paper's Fig. 7 holds and the wall point the camera looks at (their centre)."""
    from suregrip.sim.scenes import fig7_holds

    return Scene(fig7_holds(), name="fig7"), (310.0, 402.5)


def climblab_boulder_scene() -> tuple[Scene, tuple[float, float]]:
    """The ClimbLab 1 m boulder heightfield, looked at from its centre."""
    from suregrip.sim.climblab import BOULDER_1M, load_heightfield

    grid = load_heightfield(BOULDER_1M)
    x0, x1, y0, y1 = grid.extent_mm
    return Scene(base=grid, name="climblab-boulder"), ((x0 + x1) / 2, (y0 + y1) / 2)


SCENES = {"holds": holds_scene, "climblab": climblab_boulder_scene}


def trajectory(start: CameraPose, n: int, move_mm: float, direction_world, rotation_deg: float = 0.0,
               rotation_axis_camera=(0.3, -0.5, 1.0)) -> list[CameraPose]:
    """n poses along a straight move_mm line (first at start, last at start + move), rotating
    uniformly by rotation_deg in total about an axis fixed in the camera frame."""
    u = np.asarray(direction_world, float)
    if u.shape != (3,) or not np.isfinite(u).all() or np.linalg.norm(u) == 0:
        raise InputError(f"vo sequence: direction_world must be three finite numbers, not all 0 (got {u})")
    u = u / np.linalg.norm(u)
    s = np.linspace(0.0, 1.0, n) if n > 1 else np.zeros(1)
    return [CameraPose(start.rotation @ rotation_about(rotation_axis_camera, rotation_deg * si),
                       start.position_mm + si * move_mm * u) for si in s]


def make_vo_sequence(
    scene: str | Scene = "holds",
    *,
    look_at_mm: tuple[float, float] | None = None,
    distance_mm: float = 300.0,
    move_mm: float = 20.0,
    duration_s: float = 5.0,
    fps: int = 30,
    direction_world=(0.8, 0.5, -0.33),
    rotation_deg: float = 0.0,
    texture: WallTexture | None = None,
    intr: Intrinsics | None = None,
    depth_noise: D435iNoise | None = None,
    image_noise_sigma: float = 0.0,
    seed: int = 0,
) -> VOSequence:
    """A hand-eye camera square to the wall at distance_mm, moving move_mm in duration_s.

    Frame i is at t = i / fps for i < duration_s * fps (150 frames for 5 s at 30 fps); the motion is
    uniform and the last frame sits exactly move_mm along direction_world from the first. Depth
    noise (e.g. VO_NOISE) and Gaussian image noise of image_noise_sigma grey levels take `seed`.
    """
    if isinstance(scene, str):
        if scene not in SCENES:
            raise InputError(f"vo sequence: unknown scene {scene!r}; choose one of {', '.join(SCENES)}")
        scene, centre = SCENES[scene]()
    else:
        centre = look_at_mm if look_at_mm is not None else (0.0, 0.0)
    if look_at_mm is not None:
        centre = look_at_mm
    if not 100.0 <= distance_mm <= 2000.0:
        raise InputError(f"vo sequence: distance_mm = {distance_mm} is outside 100..2000 mm")
    if isinstance(fps, bool) or not isinstance(fps, int | np.integer) or not 1 <= fps <= 300:
        raise InputError(f"vo sequence: fps must be a whole number from 1 to 300, got {fps!r}")
    n = int(round(duration_s * fps))
    if n < 2:
        raise InputError(f"vo sequence: {duration_s} s at {fps} fps gives fewer than 2 frames")
    intr = intr or Intrinsics.d435i_640x480()
    start = CameraPose.square_to_wall(centre[0], centre[1], distance_mm)
    poses = trajectory(start, n, move_mm, direction_world, rotation_deg)
    lo, _ = scene.relief_range_mm()
    renderer = SurfaceRenderer(scene, wall_footprint_mm(intr, poses, lo - 1.0, 10.0), texture, intr)
    rng = np.random.default_rng(seed)
    bgr = np.empty((n, intr.height, intr.width, 3), np.uint8)
    depth = np.empty((n, intr.height, intr.width), np.uint16)
    z_mm = None
    for i, pose in enumerate(poses):
        z_mm, colour = renderer.render(pose, z_mm)
        if image_noise_sigma > 0:
            colour = colour + rng.normal(0.0, image_noise_sigma, colour.shape).astype(np.float32)
        bgr[i] = np.clip(np.rint(colour), 0, 255).astype(np.uint8)
        depth[i] = to_z16(z_mm, intr, depth_noise, None if depth_noise is None else int(rng.integers(2**31)))
    meta = {"scene": scene.name, "distance_mm": distance_mm, "move_mm": move_mm, "duration_s": duration_s,
            "direction_world": list(map(float, direction_world)), "rotation_deg": rotation_deg,
            "texture_seed": renderer.texture.seed, "blank": renderer.texture.blank,
            "depth_noise": depth_noise is not None, "image_noise_sigma": image_noise_sigma, "seed": seed}
    return VOSequence(intr, int(fps), np.arange(n) / fps, poses, bgr, depth, meta)
