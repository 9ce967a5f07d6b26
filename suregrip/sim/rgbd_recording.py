"""Write synthetic depth + colour frames as a real RealSense recording (.db3), through pyrealsense2's recorder.

The RGB-D counterpart of sim/recording.py: a software_device with a "Stereo Module" (z16) and an
"RGB Camera" (rgb8) sensor of the same intrinsics, identity extrinsics, wrapped by rs.recorder, so a
test reads back exactly what librealsense's playback and rs.align give for a camera-made file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from suregrip.devices.realsense_recording import SIMULATED_CAMERA_NAME, import_pyrealsense2
from suregrip.errors import InputError
from suregrip.geometry import Intrinsics


def _checked(path: Path, bgr_frames, depth_frames, intr: Intrinsics) -> tuple[list, list]:
    depth = [np.asarray(f) for f in depth_frames]
    bgr = [np.asarray(f) for f in bgr_frames]
    if not depth:
        raise InputError(f"{path}: no frames to record; give at least one depth and colour frame pair")
    if len(depth) != len(bgr):
        raise InputError(f"{path}: {len(depth)} depth frames but {len(bgr)} colour frames; give them in pairs")
    for i, (d, c) in enumerate(zip(depth, bgr, strict=True)):
        if d.dtype != np.uint16 or d.shape != (intr.height, intr.width):
            raise InputError(f"{path}: depth frame {i} is {d.dtype} {d.shape}; expected uint16 "
                             f"{intr.height}x{intr.width} (the intrinsics)")
        if c.dtype != np.uint8 or c.shape != (intr.height, intr.width, 3):
            raise InputError(f"{path}: colour frame {i} is {c.dtype} {c.shape}; expected uint8 BGR "
                             f"{intr.height}x{intr.width}x3, aligned to depth")
    return bgr, depth


def write_rgbd_recording(path: str | Path, bgr_frames, depth_frames, intr: Intrinsics, fps: int = 30, *,
                         compress: bool = False) -> Path:
    """Record BGR uint8 colour (stored as rgb8) and uint16 depth pairs to a .db3; frame i at i*1000/fps ms.

    Colour has the depth intrinsics and identity extrinsics (it is already aligned to depth).
    compress=False by default: rosbag2 compression is only known to be lossless for depth.
    """
    from suregrip.sim.realsense_device import _video_stream

    path = Path(path)
    if path.suffix.lower() != ".db3":
        raise InputError(f"{path}: librealsense 2.59 records only rosbag2; the file name must end in .db3")
    if not path.parent.is_dir():
        raise InputError(f"{path}: folder {path.parent} does not exist; create it first")
    if not isinstance(intr, Intrinsics):
        raise InputError(f"{path}: intrinsics must be a suregrip.geometry.Intrinsics, got {type(intr).__name__}")
    if isinstance(fps, bool) or not isinstance(fps, int | np.integer) or not 1 <= fps <= 1000:
        raise InputError(f"{path}: fps must be a whole number from 1 to 1000, got {fps!r}")
    bgr, depth = _checked(path, bgr_frames, depth_frames, intr)
    rs = import_pyrealsense2()
    path.unlink(missing_ok=True)
    try:
        _record(rs, _video_stream, path, bgr, depth, intr, int(fps), compress)
    except RuntimeError as exc:
        raise InputError(f"{path}: pyrealsense2 could not record ({' '.join(str(exc).split())})") from None
    if not path.is_file():
        raise InputError(f"{path}: pyrealsense2 reported no error but wrote no file")
    return path


def _record(rs, video_stream, path: Path, bgr: list, depth: list, intr: Intrinsics, fps: int,
            compress: bool) -> None:
    """Feed pairs through two software sensors that a recorder wraps.

    As in sim/recording.py, the recorder flushes and closes the database only when it is destroyed,
    hence the explicit `del` once both sensors are stopped and closed.
    """
    device = rs.software_device()
    device.register_info(rs.camera_info.name, f"{SIMULATED_CAMERA_NAME} (RGB-D)")
    device.register_info(rs.camera_info.serial_number, "0000000000")
    dsensor = device.add_sensor("Stereo Module")
    dprof = dsensor.add_video_stream(video_stream(rs, rs.stream.depth, 0, intr, fps, rs.format.z16, 2))
    dsensor.add_read_only_option(rs.option.depth_units, float(intr.depth_units))
    csensor = device.add_sensor("RGB Camera")
    cprof = csensor.add_video_stream(video_stream(rs, rs.stream.color, 1, intr, fps, rs.format.rgb8, 3))
    identity = rs.extrinsics()
    identity.rotation, identity.translation = [1, 0, 0, 0, 1, 0, 0, 0, 1], [0, 0, 0]
    dprof.register_extrinsics_to(cprof, identity)
    dvp, cvp = dprof.as_video_stream_profile(), cprof.as_video_stream_profile()
    recorder = rs.recorder(str(path), device, compress)
    opened: list = []
    started: list = []
    try:
        for sensor, prof in ((dsensor, dprof), (csensor, cprof)):
            sensor.open(prof)
            opened.append(sensor)
            sensor.start(lambda _frame: None)  # the recorder taps the sensors; the sink drops frames
            started.append(sensor)
        for i, (c, d) in enumerate(zip(bgr, depth, strict=True)):
            t_ms = i * 1000.0 / fps
            f = rs.software_video_frame()
            f.pixels, f.bpp, f.stride = np.ascontiguousarray(d), 2, intr.width * 2
            f.timestamp, f.domain, f.frame_number = t_ms, rs.timestamp_domain.hardware_clock, i
            f.profile, f.depth_units = dvp, float(intr.depth_units)
            dsensor.on_video_frame(f)
            g = rs.software_video_frame()
            g.pixels, g.bpp, g.stride = np.ascontiguousarray(c[..., ::-1]), 3, intr.width * 3
            g.timestamp, g.domain, g.frame_number = t_ms, rs.timestamp_domain.hardware_clock, i
            g.profile = cvp
            csensor.on_video_frame(g)
    finally:
        for sensor in started:
            sensor.stop()
        for sensor in opened:
            sensor.close()
        del recorder
