"""Visual odometry accuracy and speed on synthetic 5 s / 20 mm moves and on a recording of one.

Prints ATE (RMS, max), final drift and time per 640x480 frame (median, p95) for RGBDOdometry;
the goal of the issue is <= 0.5 mm ATE and <= 20 ms per frame. No asserts: figures only.
Run: .venv/bin/python benchmarks/bench_vo.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from suregrip.devices.rgbd_recording import read_rgbd_recording
from suregrip.gripstate.odometry import RGBDOdometry, trajectory_error_mm
from suregrip.sim.rgbd_recording import write_rgbd_recording
from suregrip.sim.texture import WallTexture
from suregrip.sim.vo_sequence import VO_NOISE, make_vo_sequence


def run_vo(seq, bgr=None, depth=None) -> dict:
    bgr = seq.bgr if bgr is None else bgr
    depth = seq.depth if depth is None else depth
    vo = RGBDOdometry(seq.intr, initial_pose=seq.poses[0])
    est, ok, var, dt = [], [], [], []
    for c, d in zip(bgr, depth, strict=True):
        t0 = time.perf_counter()
        r = vo.track(c, d)
        dt.append(time.perf_counter() - t0)
        est.append(r.position_mm)
        ok.append(r.ok)
        var.append(r.var_mm2)
    err = trajectory_error_mm(np.array(est), seq.positions_mm)
    ms = np.array(dt[1:]) * 1e3  # frame 0 only builds the first keyframe
    return {**err, "ok": int(np.sum(ok)), "frames": len(ok), "keyframes": vo.keyframes,
            "ms_median": float(np.median(ms)), "ms_p95": float(np.percentile(ms, 95)),
            "sigma_mm_median": float(np.sqrt(np.median(var[1:])))}


def line(name: str, r: dict, gen_s: float | None = None) -> str:
    gen = f"  (sequence {gen_s:.1f} s)" if gen_s is not None else ""
    return (f"{name:<38} ATE rms {r['rms_mm']:.3f} mm  max {r['max_mm']:.3f} mm  final {r['final_mm']:.3f} mm  "
            f"ok {r['ok']}/{r['frames']}  kf {r['keyframes']}  sigma~{r['sigma_mm_median']:.3f} mm  "
            f"{r['ms_median']:.1f} ms median  {r['ms_p95']:.1f} ms p95{gen}")


CASES = [
    ("holds, clean, texture 0", dict(scene="holds")),
    ("holds, clean, texture 1, 1.5 deg roll", dict(scene="holds", texture=WallTexture(seed=1), rotation_deg=1.5)),
    ("holds, D435i depth + image noise 2", dict(scene="holds", depth_noise=VO_NOISE, image_noise_sigma=2.0,
                                                 seed=7)),
    ("climblab, clean, texture 2", dict(scene="climblab", texture=WallTexture(seed=2), distance_mm=250.0)),
    ("climblab, noise, texture 3, 220 mm", dict(scene="climblab", texture=WallTexture(seed=3), distance_mm=220.0,
                                                 depth_noise=VO_NOISE, image_noise_sigma=3.0, seed=3)),
]


def main() -> None:
    print("RGBDOdometry: 150 frames, 640x480, 20 mm straight move over 5 s at 30 fps")
    first = None
    for name, kw in CASES:
        t0 = time.perf_counter()
        seq = make_vo_sequence(**kw)
        gen_s = time.perf_counter() - t0
        first = first or seq
        print(line(name, run_vo(seq), gen_s), flush=True)
    seq = make_vo_sequence(scene="holds", depth_noise=VO_NOISE, image_noise_sigma=2.0, seed=7)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "vo.db3"
        t0 = time.perf_counter()
        write_rgbd_recording(path, seq.bgr, seq.depth, seq.intr, seq.fps)
        t_write = time.perf_counter() - t0
        for align in (True, False):
            t0 = time.perf_counter()
            rec = read_rgbd_recording(path, align=align)
            t_read = time.perf_counter() - t0
            r = run_vo(seq, rec.bgr, rec.depth)
            print(line(f"recording (noisy), rs.align={align}", r)
                  + f"  [write {t_write:.1f} s, read {t_read:.1f} s, {len(rec)} pairs, "
                    f"{path.stat().st_size / 1e6:.0f} MB]", flush=True)


if __name__ == "__main__":
    main()
