"""Write synthetic depth frames as a real RealSense recording, through pyrealsense2's own recorder.

Tests and demos use this as the camera peer: the file is made by librealsense (software_device
+ recorder), so reading it back exercises exactly the playback code a camera-made file does.
librealsense 2.59 records only rosbag2 (.db3); it still plays ROS1 .bag files but cannot write them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from suregrip.devices.realsense_recording import import_pyrealsense2
from suregrip.errors import InputError
from suregrip.geometry import Intrinsics


def _checked_frames(frames: list[np.ndarray], intr: Intrinsics, path: Path) -> list[np.ndarray]:
    if isinstance(frames, np.ndarray):
        frames = [frames] if frames.ndim == 2 else list(frames)
    if len(frames) == 0:
        raise InputError(f"{path}: no frames to record; give at least one depth image")
    out = []
    for i, frame in enumerate(frames):
        arr = np.asarray(frame)
        if arr.dtype != np.uint16:
            raise InputError(
                f"{path}: frame {i} has dtype {arr.dtype}; depth frames must be uint16 raw counts "
                f"(depth in metres / depth_units {intr.depth_units})"
            )
        if arr.shape != (intr.height, intr.width):
            raise InputError(
                f"{path}: frame {i} has shape {arr.shape}, but the intrinsics say "
                f"{intr.height}x{intr.width} (height x width)"
            )
        out.append(np.ascontiguousarray(arr))
    return out


def write_recording(
    path: str | Path, frames: list[np.ndarray], intr: Intrinsics, fps: int = 30, *, compress: bool = True
) -> Path:
    """Record uint16 depth frames (z16, depth_units = intr.depth_units) to a .db3 file; returns its path.

    Frame i gets frame number i and timestamp i * 1000 / fps ms. compress=True stores librealsense's
    lossless compressedDepth (smaller; still bit-exact on read-back). An existing file is replaced.
    """
    path = Path(path)
    if path.suffix.lower() != ".db3":
        raise InputError(
            f"{path}: pyrealsense2 records only rosbag2 files; give a path ending in .db3 "
            "(ROS1 .bag can be played but no longer written)"
        )
    if not path.parent.is_dir():
        raise InputError(f"{path}: folder {path.parent} does not exist; create it first")
    if not isinstance(intr, Intrinsics):
        raise InputError(f"{path}: intrinsics must be a suregrip.geometry.Intrinsics, got {type(intr).__name__}")
    if isinstance(fps, bool) or not isinstance(fps, int | np.integer) or not 1 <= fps <= 1000:
        raise InputError(f"{path}: fps must be a whole number from 1 to 1000, got {fps!r}")
    data = _checked_frames(frames, intr, path)
    rs = import_pyrealsense2()
    try:
        _record(rs, path, data, intr, int(fps), compress)
    except RuntimeError as exc:
        raise InputError(f"{path}: pyrealsense2 could not record ({' '.join(str(exc).split())})") from None
    if not path.is_file():
        raise InputError(f"{path}: pyrealsense2 reported no error but wrote no file")
    return path


def _record(rs, path: Path, frames: list[np.ndarray], intr: Intrinsics, fps: int, compress: bool) -> None:
    """Feed the frames through a software depth sensor that a recorder wraps.

    The recorder writes SQLite in the background and only flushes and closes the database when the
    recorder object is destroyed: without the explicit `del` the file is short of frames, or not
    even a valid database, until (or even after) the interpreter exits.
    """
    device = rs.software_device()
    device.register_info(rs.camera_info.name, "SureGrip simulated D435i")
    device.register_info(rs.camera_info.serial_number, "0000000000")
    sensor = device.add_sensor("Stereo Module")

    ri = rs.intrinsics()
    ri.width, ri.height = intr.width, intr.height
    ri.fx, ri.fy, ri.ppx, ri.ppy = intr.fx, intr.fy, intr.ppx, intr.ppy
    ri.model = rs.distortion.brown_conrady
    ri.coeffs = [0.0] * 5

    stream = rs.video_stream()
    stream.type = rs.stream.depth
    stream.index = 0
    stream.uid = 0
    stream.width, stream.height, stream.fps, stream.bpp, stream.fmt = intr.width, intr.height, fps, 2, rs.format.z16
    stream.intrinsics = ri
    profile = sensor.add_video_stream(stream)
    sensor.add_read_only_option(rs.option.depth_units, float(intr.depth_units))
    video_profile = profile.as_video_stream_profile()

    recorder = rs.recorder(str(path), device, compress)
    started = opened = False
    try:
        sensor.open(profile)
        opened = True
        sensor.start(lambda _frame: None)  # the recorder taps the sensor; the sink just drops frames
        started = True
        for i, pixels in enumerate(frames):
            frame = rs.software_video_frame()
            frame.pixels = pixels
            frame.bpp = 2
            frame.stride = intr.width * 2
            frame.timestamp = i * 1000.0 / fps
            frame.domain = rs.timestamp_domain.hardware_clock
            frame.frame_number = i
            frame.profile = video_profile
            frame.depth_units = float(intr.depth_units)
            sensor.on_video_frame(frame)
    finally:
        if started:
            sensor.stop()
        if opened:
            sensor.close()
        del recorder
