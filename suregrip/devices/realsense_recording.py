"""Read depth frames and intrinsics from RealSense recordings (.db3 rosbag2, legacy ROS1 .bag).

Everything goes through pyrealsense2's own playback, so what we read is what librealsense reads.
pyrealsense2 is imported inside the functions: the package must import (and `labrun detect` must
work on .npy / .png) on a machine without it. Every failure is an InputError naming the file.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import closing
from pathlib import Path
from types import ModuleType

import numpy as np

from suregrip.devices.recording_index import depth_frame_numbers, missing_frames_error
from suregrip.errors import InputError
from suregrip.geometry import Intrinsics

#: suffixes librealsense 2.59 plays: ".db3" is rosbag2 (SQLite), anything else goes to its ROS1 reader
RECORDING_SUFFIXES = (".db3", ".bag")
_SQLITE_MAGIC = b"SQLite format 3\x00"
_ROS1_MAGIC = b"#ROSBAG V2.0"
#: the camera name SureGrip's simulator writes into its recordings (sim/recording.py, sim/rgbd_recording.py);
#: a recording whose camera name starts with it holds rendered frames, not measured ones
SIMULATED_CAMERA_NAME = "SureGrip simulated D435i"
#: how long one wait for the next frameset lasts; end of file is told by the playback status, not this
_POLL_MS = 50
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


_CONTEXT = None


def _context(rs: ModuleType):
    """One librealsense context for the process.

    A pipeline made without one creates and destroys its own context, and the teardown of the last
    context costs ~100 ms per read (device watcher, usage-statistics file in ~/.rum); kept alive,
    a read of a small file takes a few milliseconds.
    """
    global _CONTEXT
    if _CONTEXT is None:
        _CONTEXT = rs.context()
    return _CONTEXT


def _start_playback(rs: ModuleType, path: Path, depth_only: bool):
    """Start a pipeline on the file with playback already non-real-time.

    Setting real-time off after `pipeline.start` (the usual recipe) races the player: frames
    recorded close together are dropped before the flag takes effect. Resolving the config first
    gives the very device `start` then uses, so the flag is set before the first frame is played.
    """
    pipe = rs.pipeline(_context(rs))
    cfg = rs.config()
    cfg.enable_device_from_file(str(path), repeat_playback=False)
    if depth_only:
        cfg.enable_stream(rs.stream.depth)
    resolved = cfg.resolve(rs.pipeline_wrapper(pipe))
    playback = resolved.get_device().as_playback()
    playback.set_real_time(False)
    profile = pipe.start(cfg)
    return pipe, profile, profile.get_device().as_playback()


def _stop(rs: ModuleType, pipe, playback) -> None:
    """Stop the pipeline and let the player's thread go idle before the device can be freed.

    pipeline.stop() returns while the playback thread is still winding down. If the last Python
    reference to the device goes at that moment, librealsense 2.59 destroys the device under that
    thread and the process dies (SIGSEGV or "pure virtual method called"): 300 reads of frame 0 of a
    3-frame file, each stopping mid-file, killed 11 processes of 12. Waiting for the stopped status,
    then pause() (which queues a task on that thread and waits for it) drains the thread first.
    """
    pipe.stop()
    deadline = time.monotonic() + 2.0
    while playback.current_status() != rs.playback_status.stopped and time.monotonic() < deadline:
        time.sleep(0.001)
    try:
        playback.pause()
    except RuntimeError:
        pass


def _open_depth(rs: ModuleType, path: Path):
    """Start depth playback, or explain why the file cannot give depth."""
    try:
        return _start_playback(rs, path, depth_only=True)
    except RuntimeError as exc:
        first_error = exc
    # The depth-only request failed: find out whether the file is unreadable or just lacks depth.
    # Resolving (without starting) lists what the file holds and leaves no playback thread running.
    cfg = rs.config()
    cfg.enable_device_from_file(str(path), repeat_playback=False)
    try:
        resolved = cfg.resolve(rs.pipeline_wrapper(rs.pipeline(_context(rs))))
        streams = ", ".join(f"{sp.stream_type().name} {sp.format().name}" for sp in resolved.get_streams())
    except RuntimeError as exc:
        if "No streams are selected" not in str(exc):
            raise _unreadable(path, exc) from None
        streams = ""
    if not streams:
        raise InputError(
            f"{path}: the recording holds no streams (no frames were recorded); record depth again"
        )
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


def framesets(rs: ModuleType, path: Path, pipe, playback) -> Iterator:
    """Each frameset of a playback until it stops; InputError when it stalls.

    The generator drops its own reference as soon as the consumer resumes it; a consumer that stops
    early must close() it before stopping the pipeline, so no frame outlives the device.
    """
    last_progress = time.monotonic()
    while True:
        ok, frameset = pipe.try_wait_for_frames(_POLL_MS)
        if not ok:
            del frameset
            if playback.current_status() == rs.playback_status.stopped:
                return
            if time.monotonic() - last_progress > _STALL_S:
                raise InputError(
                    f"{path}: playback stalled (no frame for {_STALL_S:.0f} s); the file may be damaged"
                )
            continue
        last_progress = time.monotonic()
        yield frameset
        del frameset


#: playback is started this many times before missing frames are reported (librealsense can drop the
#: first frames of a file at start; a second start has always delivered them in our tests)
PLAY_ATTEMPTS = 3


def _play_to(rs: ModuleType, path: Path, pipe, profile, playback, target: int, after: set[int]):
    """Play depth frames until frame number `target`; return (image, intrinsics, numbers seen).

    Stops early, with no image, once a frame of `after` (those the file holds after the target)
    arrives without the target: playback dropped it. Frame objects never outlive the pipeline.
    """
    seen: set[int] = set()
    with closing(framesets(rs, path, pipe, playback)) as stream:
        for frameset in stream:
            depth = frameset.get_depth_frame()
            del frameset
            if not depth:
                continue
            number = int(depth.get_frame_number())
            seen.add(number)
            if number == target:
                image = np.array(np.asanyarray(depth.get_data()), dtype=np.uint16, copy=True)
                intr = _intrinsics(rs, profile, depth)
                del depth
                return image, intr, seen
            del depth
            if number in after:
                break
    return None, None, seen


def read_recording(path: str | Path, frame_index: int = 0) -> tuple[np.ndarray, Intrinsics]:
    """Depth image number frame_index (0-based, in file order) of a recording, with its intrinsics.

    The frame is found by its frame number from the file's index, so a frame that playback drops
    is read again (up to PLAY_ATTEMPTS starts) or reported, never replaced by its neighbour. The
    image is a copy (2-D uint16, raw z16 counts): librealsense recycles frame memory once the
    pipeline stops.
    """
    path = Path(path)
    if isinstance(frame_index, bool) or not isinstance(frame_index, int | np.integer) or frame_index < 0:
        raise InputError(f"{path}: frame index must be a whole number >= 0, got {frame_index!r}")
    _check_file(path)
    rs = import_pyrealsense2()
    opened = _open_depth(rs, path)                     # librealsense says first why a file gives no depth
    try:
        expected = depth_frame_numbers(path)
        count = len(expected)
        if count == 0:
            raise InputError(f"{path}: the recording has a depth stream but no depth frames; record again")
        if frame_index >= count:
            raise InputError(
                f"{path}: frame {frame_index} does not exist: the recording has {count} depth "
                f"frame{'s' if count != 1 else ''}, numbered 0..{count - 1}"
            )
    except InputError:
        _stop(rs, opened[0], opened[2])
        raise
    target, after = expected[frame_index], set(expected[frame_index + 1:])
    seen: set[int] = set()
    for attempt in range(PLAY_ATTEMPTS):
        pipe, profile, playback = opened if attempt == 0 else _open_depth(rs, path)
        try:
            image, intr, got = _play_to(rs, path, pipe, profile, playback, target, after)
        except RuntimeError as exc:
            raise _unreadable(path, exc) from None
        finally:
            _stop(rs, pipe, playback)
        seen |= got
        if image is not None:
            if image.ndim != 2:
                raise InputError(f"{path}: depth frame {frame_index} is not a 2-D z16 image")
            return image, intr
    missing = [n for n in expected[:frame_index + 1] if n not in seen]
    raise missing_frames_error(path, missing, len(expected), PLAY_ATTEMPTS)


_NAME_CONTEXT = None


def _name_context(rs: ModuleType):
    """A context of its own for camera_name's load_device: in the pipelines' context a file played a
    moment ago can still be loaded (its playback winds down after stop), and a second load of it is
    refused ("device already in context")."""
    global _NAME_CONTEXT
    if _NAME_CONTEXT is None:
        _NAME_CONTEXT = rs.context()
    return _NAME_CONTEXT


def camera_name(path: str | Path) -> str:
    """The camera name a recording carries (librealsense's camera_info.name of its playback device;
    "" when the file gives none): how a playback tells a simulator's recording from a camera's."""
    path = Path(path)
    _check_file(path)
    rs = import_pyrealsense2()
    ctx = _name_context(rs)
    try:
        device = ctx.load_device(str(path))
    except RuntimeError as exc:
        raise _unreadable(path, exc) from None
    try:
        return str(device.get_info(rs.camera_info.name)) if device.supports(rs.camera_info.name) else ""
    finally:
        ctx.unload_device(str(path))


def count_depth_frames(path: str | Path) -> int:
    """Number of depth frames the recording holds, from its index (rosbags; no playback)."""
    path = Path(path)
    _check_file(path)
    return len(depth_frame_numbers(path))
