"""Read depth frames and intrinsics from RealSense recordings (.db3 rosbag2, legacy ROS1 .bag).

Everything goes through pyrealsense2's own playback, so what we read is what librealsense reads.
pyrealsense2 is imported inside the functions: the package must import (and `labrun detect` must
work on .npy / .png) on a machine without it. Every failure is an InputError naming the file.
"""

from __future__ import annotations

import time
from pathlib import Path
from types import ModuleType

import numpy as np

from suregrip.errors import InputError
from suregrip.geometry import Intrinsics

#: suffixes librealsense 2.59 plays: ".db3" is rosbag2 (SQLite), anything else goes to its ROS1 reader
RECORDING_SUFFIXES = (".db3", ".bag")
_SQLITE_MAGIC = b"SQLite format 3\x00"
_ROS1_MAGIC = b"#ROSBAG V2.0"
#: how long one wait for the next frameset lasts; end of file is told by the playback status, not this
_POLL_MS = 200
#: a playback that neither delivers a frame nor stops for this long is stuck, not slow
_STALL_S = 10.0


def import_pyrealsense2() -> ModuleType:
    """Import pyrealsense2, turning a missing wheel or a missing libusb into one actionable line."""
    try:
        import pyrealsense2 as rs
    except ImportError as exc:
        raise InputError(
            f"RealSense recordings need pyrealsense2, which cannot be imported ({exc}): "
            "run `pip install pyrealsense2`; on Linux it also needs libusb "
            "(`apt-get install libusb-1.0-0`)"
        ) from None
    return rs


def _check_file(path: Path) -> None:
    """Fail before librealsense does: its messages for these cases are long and vague."""
    if not path.exists():
        raise InputError(f"{path}: no such file; give the path of a RealSense recording (.db3 or .bag)")
    if not path.is_file():
        raise InputError(f"{path}: is not a file; give the path of a RealSense recording (.db3 or .bag)")
    if path.suffix.lower() not in RECORDING_SUFFIXES:
        raise InputError(
            f"{path}: not a RealSense recording (expected a .db3 or .bag file, got '{path.suffix}')"
        )
    with path.open("rb") as fh:
        head = fh.read(16)
    # librealsense picks the reader by suffix alone, so a renamed file fails with a confusing message
    if path.suffix.lower() == ".db3" and head.startswith(_ROS1_MAGIC):
        raise InputError(f"{path}: is a ROS1 bag with a .db3 suffix; rename it to .bag")
    if path.suffix.lower() == ".bag" and head.startswith(_SQLITE_MAGIC):
        raise InputError(f"{path}: is a rosbag2 (SQLite) recording with a .bag suffix; rename it to .db3")


def _one_line(exc: BaseException) -> str:
    """librealsense's message on one line, without its 'Failed to resolve request ... Reason:' preamble."""
    text = " ".join(str(exc).split())
    return text.split("Reason: ", 1)[-1]


def _unreadable(path: Path, exc: BaseException) -> InputError:
    return InputError(
        f"{path}: not a readable RealSense recording (pyrealsense2: {_one_line(exc)}); "
        "give a complete .db3 or .bag file recorded by librealsense (RealSense Viewer, rs-record, labrun)"
    )


def _start_playback(rs: ModuleType, path: Path, depth_only: bool):
    """Start a pipeline on the file with playback already non-real-time.

    Setting real-time off after `pipeline.start` (the usual recipe) races the player: frames
    recorded close together are dropped before the flag takes effect. Resolving the config first
    gives the very device `start` then uses, so the flag is set before the first frame is played.
    """
    pipe = rs.pipeline()
    cfg = rs.config()
    cfg.enable_device_from_file(str(path), repeat_playback=False)
    if depth_only:
        cfg.enable_stream(rs.stream.depth)
    resolved = cfg.resolve(rs.pipeline_wrapper(pipe))
    playback = resolved.get_device().as_playback()
    playback.set_real_time(False)
    profile = pipe.start(cfg)
    return pipe, profile, profile.get_device().as_playback()


def _open_depth(rs: ModuleType, path: Path):
    """Start depth playback, or explain why the file cannot give depth."""
    try:
        return _start_playback(rs, path, depth_only=True)
    except RuntimeError as exc:
        first_error = exc
    # The depth-only request failed: find out whether the file is unreadable or just lacks depth.
    try:
        pipe, profile, _ = _start_playback(rs, path, depth_only=False)
    except RuntimeError as exc:
        if "No streams are selected" in str(exc):
            raise InputError(
                f"{path}: the recording holds no streams (no frames were recorded); record depth again"
            ) from None
        raise _unreadable(path, exc) from None
    try:
        streams = ", ".join(
            f"{sp.stream_type().name} {sp.format().name}" for sp in profile.get_streams()
        ) or "none"
    finally:
        pipe.stop()
    raise InputError(
        f"{path}: the recording has no depth stream (it holds: {streams}); record with depth enabled"
    ) from first_error


def _intrinsics(rs: ModuleType, profile, depth_frame) -> Intrinsics:
    """Intrinsics of the depth stream; depth units from the depth sensor, else from the frame."""
    vsp = depth_frame.get_profile().as_video_stream_profile()
    ri = vsp.get_intrinsics()
    sensor = profile.get_device().first_depth_sensor()
    if sensor.supports(rs.option.depth_units):
        units = sensor.get_depth_scale()
    else:
        # without the option get_depth_scale() answers a default 0.001, while the frames know better
        units = depth_frame.as_depth_frame().get_units()
    return Intrinsics(
        width=int(ri.width), height=int(ri.height),
        fx=_f32(ri.fx), fy=_f32(ri.fy), ppx=_f32(ri.ppx), ppy=_f32(ri.ppy), depth_units=_f32(units),
    )


def _f32(value: float) -> float:
    """librealsense stores float32: give back the shortest decimal of it (384.2, not 384.2000122)."""
    return float(np.format_float_positional(np.float32(value), unique=True, trim="0"))


def _depth_frames(rs: ModuleType, path: Path, pipe, playback):
    """Yield the depth frames in playback order until the player reports the end of the file."""
    last_progress = time.monotonic()
    while True:
        ok, frameset = pipe.try_wait_for_frames(_POLL_MS)
        if not ok:
            if playback.current_status() == rs.playback_status.stopped:
                return
            if time.monotonic() - last_progress > _STALL_S:
                raise InputError(
                    f"{path}: playback stalled (no frame for {_STALL_S:.0f} s); the file may be damaged"
                )
            continue
        last_progress = time.monotonic()
        depth = frameset.get_depth_frame()
        if depth:
            yield depth


def read_recording(path: str | Path, frame_index: int = 0) -> tuple[np.ndarray, Intrinsics]:
    """Depth image number frame_index (0-based, in playback order) of a recording, with its intrinsics.

    The image is a copy (2-D uint16, raw z16 counts): librealsense recycles frame memory once
    the pipeline stops.
    """
    path = Path(path)
    if isinstance(frame_index, bool) or not isinstance(frame_index, int | np.integer) or frame_index < 0:
        raise InputError(f"{path}: frame index must be a whole number >= 0, got {frame_index!r}")
    _check_file(path)
    rs = import_pyrealsense2()
    pipe, profile, playback = _open_depth(rs, path)
    count = 0
    try:
        try:
            for depth in _depth_frames(rs, path, pipe, playback):
                if count == frame_index:
                    image = np.array(np.asanyarray(depth.get_data()), dtype=np.uint16, copy=True)
                    if image.ndim != 2:
                        raise InputError(f"{path}: depth frame {frame_index} is not a 2-D z16 image")
                    return image, _intrinsics(rs, profile, depth)
                count += 1
        except RuntimeError as exc:
            raise _unreadable(path, exc) from None
    finally:
        pipe.stop()
    if count == 0:
        raise InputError(f"{path}: the recording has a depth stream but no depth frames; record again")
    raise InputError(
        f"{path}: frame {frame_index} does not exist: the recording has {count} depth "
        f"frame{'s' if count != 1 else ''}, numbered 0..{count - 1}"
    )


def count_depth_frames(path: str | Path) -> int:
    """Number of depth frames the recording plays (reads the whole file)."""
    path = Path(path)
    _check_file(path)
    rs = import_pyrealsense2()
    pipe, _, playback = _open_depth(rs, path)
    try:
        return sum(1 for _ in _depth_frames(rs, path, pipe, playback))
    except RuntimeError as exc:
        raise _unreadable(path, exc) from None
    finally:
        pipe.stop()
