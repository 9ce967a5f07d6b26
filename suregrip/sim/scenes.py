"""Built-in scenes with their camera and ground truth, as the tests, demo and benchmarks use them."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from suregrip.geometry import CameraPose, Intrinsics, look_at
from suregrip.sim.climblab import BOULDER_1M, TEST_FIELD, load_heightfield
from suregrip.sim.noise import D435iNoise, to_z16
from suregrip.sim.render import render_depth_mm
from suregrip.sim.scene import Hold, Rock, Scene, SphericalCap, TruncatedCone


@dataclass
class RenderedScene:
    """A clean render, from which noisy frames of any seed are cheap to draw."""

    scene: Scene
    intr: Intrinsics
    pose: CameraPose
    z_mm: np.ndarray
    truth: dict = field(default_factory=dict)

    def frame(self, noise: D435iNoise | None = None, seed: int | None = None) -> np.ndarray:
        return to_z16(self.z_mm, self.intr, noise, seed)


def _holds_truth(holds: tuple[Hold, ...]) -> list[dict]:
    return [
        {"id": i + 1, "kind": type(h).__name__, "axis_world_mm": [h.x_mm, h.y_mm], "height_mm": h.height_mm}
        for i, h in enumerate(holds)
    ]


def render_scene(scene: Scene, pose: CameraPose, intr: Intrinsics | None = None) -> RenderedScene:
    intr = intr or Intrinsics.d435i_640x480()
    z = render_depth_mm(scene, intr, pose)
    return RenderedScene(scene, intr, pose, z, {"scene": scene.name, "holds": _holds_truth(scene.holds)})


def cone_scene(incline_deg: float = 60.0, distance_mm: float = 450.0, incline_upper_deg: float | None = None,
               base_diameter_mm: float = 135.0, height_mm: float = 61.0, offset_mm=(0.0, 0.0),
               roll_deg: float = 0.0) -> RenderedScene:
    """The paper's truncated cone (h 61 mm, base Ø135 mm) on a flat wall, camera square to it."""
    cone = TruncatedCone(0.0, 0.0, base_diameter_mm, height_mm, incline_deg, incline_upper_deg)
    pose = CameraPose.square_to_wall(-offset_mm[0], -offset_mm[1], distance_mm, roll_deg)
    return render_scene(Scene((cone,), name=f"cone{incline_deg:g}"), pose)


def fig7_holds() -> tuple[Hold, ...]:
    """Four holds laid out as in the paper's Fig. 7 / Table III (axes at x 220/400, y 325/480 mm)."""
    return (
        TruncatedCone(220.0, 480.0, 110.0, 50.0, 60.0),
        SphericalCap(400.0, 480.0, 100.0, 40.0),
        Rock(220.0, 325.0, 105.0, 45.0, seed=3),
        TruncatedCone(400.0, 325.0, 110.0, 50.0, 70.0),
    )


def fig7_scene(distance_mm: float = 450.0) -> RenderedScene:
    pose = CameraPose.square_to_wall(310.0, 402.5, distance_mm)
    return render_scene(Scene(fig7_holds(), name="fig7"), pose)


def climblab_scene(which: str = "boulder", distance_mm: float = 450.0) -> RenderedScene:
    """A ClimbLab heightfield seen square-on from distance_mm above its z = 0 plane, centred."""
    grid = load_heightfield(BOULDER_1M if which == "boulder" else TEST_FIELD)
    x0, x1, y0, y1 = grid.extent_mm
    pose = CameraPose.square_to_wall((x0 + x1) / 2, (y0 + y1) / 2, distance_mm)
    return render_scene(Scene(base=grid, name=f"climblab-{which}"), pose)


def oblique_view(rendered: RenderedScene, tilt_deg: float, yaw_deg: float = 0.0) -> RenderedScene:
    """The same scene from the same distance to the point the square-on camera looks at, tilted
    tilt_deg from the wall's normal (the camera below, looking up the wall) and turned yaw_deg to
    the side: a hand-eye camera's view, with its pose."""
    pose = rendered.pose
    distance = float(pose.position_mm[2])
    target = np.array([pose.position_mm[0], pose.position_mm[1], 0.0])
    t, y = np.radians(tilt_deg), np.radians(yaw_deg)
    eye = target + distance * np.array([np.sin(y) * np.cos(t), -np.sin(t), np.cos(y) * np.cos(t)])
    return render_scene(rendered.scene, look_at(eye, target), rendered.intr)


BUILTIN = {
    "cone60": lambda d: cone_scene(60.0, d),
    "cone50": lambda d: cone_scene(50.0, d),
    "cone70": lambda d: cone_scene(70.0, d),
    "fig7": fig7_scene,
    "climblab-boulder": lambda d: climblab_scene("boulder", d),
    "climblab-testfield": lambda d: climblab_scene("testfield", d),
}
