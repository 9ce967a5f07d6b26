"""One simulated bench that every simulated device draws on, so gauge, camera and limb agree.

The runner stages each trial's condition (cone, pull angle, fingers, sample, grip case) into the
world; a real rig ignores staging because the operator sets the bench up by hand. Pull forces are
calibrated on the papers' published means (sim/calibration.py) with trial-to-trial scatter: a
simulated run reproduces the papers' shape, it does not measure anything.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from suregrip.geometry import CameraPose, Intrinsics
from suregrip.sim.calibration import SAMPLES_N, calibration_note, finger_set_share, table_i_mean_N
from suregrip.sim.noise import D435iNoise
from suregrip.sim.scene import Hold, Rock, Scene, SphericalCap, TruncatedCone
from suregrip.sim.scenes import RenderedScene, render_scene

SAMPLE_SCENES: dict[str, Hold] = {
    # stand-ins for the paper's three evaluation samples (Fig. 8), centred on the wall origin
    "cone50": TruncatedCone(0.0, 0.0, 135.0, 61.0, 50.0),
    "pu_hold": SphericalCap(0.0, 0.0, 100.0, 35.0),
    "limestone": TruncatedCone(0.0, 0.0, 120.0, 55.0, 72.0),
}
FIG7_KINDS = ("cone60", "cap", "rock", "cone70")
log = logging.getLogger(__name__)


def _climblab(which: str) -> Scene:
    from suregrip.sim.climblab import BOULDER_1M, TEST_FIELD, load_heightfield

    return Scene(base=load_heightfield(BOULDER_1M if which == "boulder" else TEST_FIELD), name=f"climblab-{which}")


def _fig7() -> Scene:
    from suregrip.sim.scenes import fig7_holds

    return Scene(fig7_holds(), name="fig7")


#: the terrains a map protocol's `scene:` names (suregrip/protocol/schema.py::MAP_SCENE_NAMES), world frame
MAP_SCENES = {
    "cone75": lambda: Scene((TruncatedCone(0.0, 0.0, 110.0, 50.0, 75.0),), name="cone75"),
    "cone50": lambda: Scene((TruncatedCone(0.0, 0.0, 135.0, 61.0, 50.0),), name="cone50"),
    "cone60": lambda: Scene((TruncatedCone(0.0, 0.0, 135.0, 61.0, 60.0),), name="cone60"),
    "cone70": lambda: Scene((TruncatedCone(0.0, 0.0, 135.0, 61.0, 70.0),), name="cone70"),
    "fig7": _fig7,
    "climblab-boulder": lambda: _climblab("boulder"),
    "climblab-testfield": lambda: _climblab("testfield"),
}


@dataclass
class ForceCurve:
    """Tension over time while pulled: rises, peaks, drops as the spines let go."""

    peak_N: float
    rise_s: float
    noise_N: float
    rng: np.random.Generator

    def at(self, t_s: np.ndarray) -> np.ndarray:
        t = np.asarray(t_s, float)
        rising = self.peak_N * np.clip(t / self.rise_s, 0, 1) ** 1.3
        after = np.clip((t - self.rise_s) / 0.05, 0, 1)
        f = rising * (1 - after) + 0.02 * self.peak_N * after
        return f + self.rng.normal(0, self.noise_N, t.shape)


@dataclass
class SimWorld:
    seed: int = 0
    distance_mm: float = 450.0
    intr: Intrinsics = field(default_factory=Intrinsics.d435i_640x480)
    noise: D435iNoise | None = field(default_factory=D435iNoise)
    scatter: float = 0.08
    gauge_noise_N: float = 0.03
    condition: dict = field(default_factory=dict)
    trial: int = 0
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    scene: RenderedScene | None = None
    gripper_closed: bool = False
    limb_offset_mm: np.ndarray = field(default_factory=lambda: np.zeros(3))   # where SimLimb really is
    _cache: dict = field(default_factory=dict)
    map_scene: str | None = None                  # a map trial's terrain (MAP_SCENES), rendered from move_to poses
    notes: list[str] = field(default_factory=list)  # said once each: simulated pulls outside the calibration

    def stage(self, trial: int, condition: dict, procedure) -> None:
        """Set the bench up for one trial; the trial's randomness depends only on (seed, trial)."""
        self.trial, self.condition = trial, dict(condition)
        self.rng = np.random.default_rng([self.seed, trial])
        kind = procedure.kind
        if kind == "detect":
            self.scene = self._render(("detect", tuple(h.position_mm for h in procedure.handholds)),
                                      lambda: self._detect_scene(procedure))
        elif kind == "slope":
            c = procedure.cone
            self.scene = self._render(("cone", c.base_diameter_mm, c.height_mm, c.incline_deg), lambda: Scene(
                (TruncatedCone(0.0, 0.0, c.base_diameter_mm, c.height_mm, c.incline_deg),), name="cone"))
        elif kind == "evaluate":
            name = condition["sample"]
            hold = SAMPLE_SCENES.get(name, SAMPLE_SCENES["pu_hold"])
            self.scene = self._render(("sample", name), lambda: Scene((hold,), name=name))
        elif kind == "map":
            self.map_scene, self.scene = procedure.scene, None

    def render_at(self, pose: CameraPose) -> RenderedScene:
        """A map trial's scene seen from a camera-to-world pose; cached per (scene, pose), a render takes ~1 s."""
        name = self.map_scene or "cone75"
        key = ("map", name, tuple(np.round(pose.rotation, 9).ravel()), tuple(np.round(pose.position_mm, 6)))
        if key not in self._cache:
            scenes = self._cache.setdefault(("map-scene",), {})
            if name not in scenes:
                scenes[name] = MAP_SCENES[name]()
            self._cache[key] = render_scene(scenes[name], pose, self.intr)
        self.scene = self._cache[key]
        return self.scene

    def _render(self, key, build) -> RenderedScene:
        if key not in self._cache:
            scene = build()
            xs = [h.x_mm for h in scene.holds] or [0.0]
            ys = [h.y_mm for h in scene.holds] or [0.0]
            pose = CameraPose.square_to_wall(float(np.mean(xs)), float(np.mean(ys)), self.distance_mm)
            self._cache[key] = render_scene(scene, pose, self.intr)
        return self._cache[key]

    def _detect_scene(self, procedure) -> Scene:
        holds = []
        for i, h in enumerate(procedure.handholds):
            x, y, z = h.position_mm
            kind = FIG7_KINDS[i % len(FIG7_KINDS)]
            height = float(np.clip(z, 15.0, 61.0))   # the bases are 110 mm: taller would not fit
            if kind == "cone60":
                holds.append(TruncatedCone(x, y, 110.0, height, 60.0))
            elif kind == "cone70":
                holds.append(TruncatedCone(x, y, 110.0, height, 70.0))
            elif kind == "cap":
                holds.append(SphericalCap(x, y, max(110.0, 2.0 * height + 8.0), height))
            else:
                holds.append(Rock(x, y, 110.0, height, seed=3 + i))
        return Scene(tuple(holds), name="detect")

    # gauge ------------------------------------------------------------------
    def mean_peak_N(self) -> float:
        c = self.condition
        if "sample" in c:
            return SAMPLES_N.get(str(c["sample"]), 5.0)
        incline = float(c.get("surface_incline_deg", 60.0))
        angle = float(c.get("pull_angle_deg", 0.0))
        self._note(calibration_note(incline, angle))
        fingers = tuple(c.get("_fingers", tuple(range(1, 11))))
        return table_i_mean_N(incline, angle) * finger_set_share(fingers)

    def _note(self, text: str | None) -> None:
        """Warn once (a log line on stderr the operator sees, and `notes` for the run) per distinct note."""
        if text and text not in self.notes:
            self.notes.append(text)
            log.warning("%s", text)

    def force_curve(self) -> ForceCurve:
        peak = self.mean_peak_N() * float(np.exp(self.rng.normal(0.0, self.scatter)))
        if not self.gripper_closed:
            peak = 0.05
        return ForceCurve(peak, rise_s=float(self.rng.uniform(1.0, 2.5)), noise_N=self.gauge_noise_N, rng=self.rng)

    # camera -----------------------------------------------------------------
    def depth_frame(self) -> np.ndarray:
        if self.scene is None:
            self.scene = self._render(("empty",), lambda: Scene((), name="empty wall"))
        seed = int(self.rng.integers(0, 2**31))
        return self.scene.frame(self.noise, seed)
