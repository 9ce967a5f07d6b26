"""Terrain map: time to fuse 10 hand-eye frames into a world relief grid, and to detect on the map.

    .venv/bin/python benchmarks/bench_map.py [--repeats 7]

Ten simulated D435i frames (640x480, noisy) of a 75° truncated cone, from poses on a ring around it
(a limb sweeping the hand-eye camera); prints the median and best times of the fusion and of
`detect` on the map, with the map's size and coverage.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from suregrip.geometry import look_at
from suregrip.gripper.evaluate import detect
from suregrip.gripper.model import GripperModel
from suregrip.perception.terrain_map import DepthView, fuse_views
from suregrip.sim.noise import D435iNoise
from suregrip.sim.scene import Scene, TruncatedCone
from suregrip.sim.scenes import render_scene


def ring_views(n: int = 10, radius_mm: float = 200.0, distance_mm: float = 420.0) -> list[DepthView]:
    scene = Scene((TruncatedCone(0.0, 0.0, 110.0, 50.0, 75.0),), name="cone75")
    out = []
    for k in range(n):
        a = 2 * np.pi * k / n
        pose = look_at((radius_mm * np.cos(a), radius_mm * np.sin(a), distance_mm), (0.0, 0.0, 0.0))
        rs = render_scene(scene, pose)
        out.append(DepthView(rs.frame(D435iNoise(), k), rs.intr, rs.pose))
    return out


def timed(fn, repeats: int) -> tuple[float, float, object]:
    times, result = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times) * 1e3, min(times) * 1e3, result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--frames", type=int, default=10)
    args = ap.parse_args()
    t = time.perf_counter()
    views = ring_views(args.frames)
    print(f"rendered {len(views)} frames in {time.perf_counter() - t:.1f} s (not timed below)")
    fuse_views(views)     # warm the ray tables once, as a running limb would
    med, best, tmap = timed(lambda: fuse_views(views), args.repeats)
    s = tmap.summary()
    print(f"fuse {len(views)} frames ({sum(int(np.count_nonzero(v.depth)) for v in views) / 1e6:.2f} M points) "
          f"-> {s['cols']}x{s['rows']} cells of {s['cell_mm']} mm: median {med:.0f} ms, best {best:.0f} ms "
          f"(goal <= 200 ms)")
    print(f"  cells seen {s['cells_seen']}, gap-filled {s['cells_filled']}, views per seen cell mean "
          f"{s['views_mean']} max {s['views_max']}")
    gripper = GripperModel()
    depth, intr, pose = tmap.as_depth_frame()
    med, best, det = timed(lambda: detect(depth, intr, gripper, pose=pose), args.repeats)
    print(f"detect on the map: median {med:.0f} ms, best {best:.0f} ms, {len(det.handholds)} handhold(s); "
          f"virtual-camera lateral error <= {tmap.orthographic_error_mm():.2f} mm")
    for h in det.handholds:
        err = np.abs(h.fit.slope_deg[h.fit.contact] - 75.0)
        print(f"  hold {h.id}: world {np.round(h.centroid_world_mm, 1).tolist()}, observed "
              f"{int(h.fit.observed.sum())}/{gripper.finger_count}, slope error max {err.max():.2f} deg")


if __name__ == "__main__":
    main()
