"""Latency of the perception pipeline (detect + evaluate) on one core, against the OpenCV floor.

    python benchmarks/bench_detect.py [--frames N] [--pool K]

For each scene a small pool of noisy D435i frames is rendered up front (rendering is not timed);
frame i of the run uses pool[i % K], so the noise changes from frame to frame. The floor is the
part of the pipeline that is OpenCV primitives alone (the mode histogram, one threshold,
medianBlur 5, a 9x9 closing and findContours) on the same frames: what no amount of numpy tuning
around it can remove. This prints figures; it asserts nothing.

Rendering first also leaves glibc's allocator "warm" (its trim threshold raised by the large
arrays freed), as in any long-running process; in a fresh process that only ever runs detect, the
heap can be trimmed and re-faulted every frame, which the faults column would show.
"""

from __future__ import annotations

import os

# one thread everywhere, before numpy / OpenCV load their thread pools
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from suregrip.gripper.evaluate import detect  # noqa: E402
from suregrip.gripper.metrics import Thresholds  # noqa: E402
from suregrip.gripper.model import GripperModel  # noqa: E402
from suregrip.perception.params import DetectParams  # noqa: E402
from suregrip.sim.noise import D435iNoise  # noqa: E402
from suregrip.sim.scenes import RenderedScene, climblab_scene, fig7_scene  # noqa: E402

CAMERA_FPS = 30.0


def opencv_floor(raw: np.ndarray, margin_mm: float = 4.0, median_ksize: int = 5, close_ksize: int = 9) -> int:
    """The OpenCV-only work of a frame: mode histogram, threshold, median, closing, outer contours."""
    hist = np.bincount(raw[::2, ::2].ravel(), minlength=2)
    hist[0] = 0
    wall = int(np.argmax(hist))
    mask = cv2.inRange(raw, 1, wall - int(np.ceil(margin_mm)) - 1)   # 0 < raw < wall - margin, uint8 0/255
    mask = cv2.medianBlur(mask, median_ksize)
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (close_ksize, close_ksize))
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return len(contours)


def time_ms(fn: Callable[[np.ndarray], object], pool: list[np.ndarray], frames: int,
            warmup: int = 20) -> list[float]:
    """Per-call wall time in ms, cycling through the pool so consecutive frames differ."""
    for i in range(warmup):
        fn(pool[i % len(pool)])
    out = []
    for i in range(frames):
        frame = pool[i % len(pool)]
        t0 = time.perf_counter()
        fn(frame)
        out.append((time.perf_counter() - t0) * 1e3)
    return out


def p95(values: list[float]) -> float:
    return float(np.percentile(values, 95))


def bench_scene(name: str, rs: RenderedScene, frames: int, pool_size: int, params: DetectParams) -> dict:
    gripper, thresholds = GripperModel(), Thresholds()
    noise = D435iNoise()
    pool = [rs.frame(noise, seed) for seed in range(pool_size)]
    holds = sorted({len(detect(f, rs.intr, gripper, params, thresholds, rs.pose).handholds) for f in pool})

    def run(frame: np.ndarray) -> object:
        return detect(frame, rs.intr, gripper, params, thresholds, rs.pose)

    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    t_detect = time_ms(run, pool, frames)
    faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults) / (frames + 20)
    t_floor = time_ms(opencv_floor, pool, frames)
    med = statistics.median(t_detect)
    return {
        "scene": name, "size": f"{rs.intr.width}x{rs.intr.height}",
        "holds": "/".join(str(h) for h in holds),
        "median_ms": med, "p95_ms": p95(t_detect),
        "floor_median_ms": statistics.median(t_floor), "floor_p95_ms": p95(t_floor),
        "fps": 1e3 / med, "x_camera": 1e3 / med / CAMERA_FPS, "faults": faults,
    }


def oblique_scene(tilt_deg: float, yaw_deg: float) -> RenderedScene:
    """Four truncated cones (55-75°) seen from 0.45 m, tilted up the wall and turned sideways."""
    from suregrip.geometry import look_at
    from suregrip.sim.scene import Scene, TruncatedCone
    from suregrip.sim.scenes import render_scene

    cones = tuple(TruncatedCone(sx * 90.0, sy * 78.0, 135.0, 61.0, a)
                  for (sx, sy), a in zip(((-1, 1), (1, 1), (-1, -1), (1, -1)), (55.0, 60.0, 70.0, 75.0), strict=True))
    t, y = np.radians(tilt_deg), np.radians(yaw_deg)
    eye = 450.0 * np.array([np.sin(y) * np.cos(t), -np.sin(t), np.cos(y) * np.cos(t)])
    return render_scene(Scene(cones, name="four-cones"), look_at(eye, (0.0, 0.0, 0.0)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300, help="timed frames per scene (default 300)")
    ap.add_argument("--pool", type=int, default=8, help="pre-rendered noisy frames per scene (default 8)")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    pinned = ""
    if hasattr(os, "sched_setaffinity"):   # one core, whichever we were started on
        core = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {core})
        pinned = f", pinned to CPU {core}"

    scenes = [("fig7 (4 holds) + D435i", fig7_scene(), DetectParams()),
              ("testfield 0.45 m, mode wall", climblab_scene("testfield"), DetectParams(wall="mode"))]
    # the default 'auto' wall picks the local wall on the test field (natural terrain, holds split)
    scenes += [(f"testfield {d / 1000:.2f} m, auto=local", climblab_scene("testfield", d), DetectParams())
               for d in (450.0, 800.0)]
    # the hand-eye case: four cones seen 35° off the wall's normal, 15° sideways, pose known (wall map path)
    scenes += [("4 cones, 35° oblique, pose", oblique_scene(35.0, 15.0), DetectParams())]
    rows = [bench_scene(name, rs, args.frames, args.pool, params) for name, rs, params in scenes]

    print(f"detect + evaluate, {args.frames} frames per scene from {args.pool} noisy frames, "
          f"1 thread (cv2 {cv2.__version__}, numpy {np.__version__}{pinned})")
    head = (f"{'scene':<30} {'image':>7} {'holds':>5} {'median':>8} {'p95':>8} "
            f"{'floor med':>9} {'floor p95':>9} {'x floor':>7} {'fps':>6} {'x30fps':>6} {'faults':>6}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['scene']:<30} {r['size']:>7} {r['holds']:>5} {r['median_ms']:>6.2f}ms "
              f"{r['p95_ms']:>6.2f}ms {r['floor_median_ms']:>7.2f}ms {r['floor_p95_ms']:>7.2f}ms "
              f"{r['median_ms'] / r['floor_median_ms']:>6.1f}x "
              f"{r['fps']:>6.0f} {r['x_camera']:>5.1f}x {r['faults']:>6.1f}")
    print("x floor = median / floor median, measured in this run (the speed goals are these ratios);")
    print("floor = mode histogram + threshold + medianBlur 5 + closing 9x9 + findContours (OpenCV alone);")
    print("faults = minor page faults per detect call (memory the allocator handed back and had to re-map)")


if __name__ == "__main__":
    main()
