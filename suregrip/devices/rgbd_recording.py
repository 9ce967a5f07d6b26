"""Read depth + colour frame pairs from a RealSense recording, colour aligned to depth by rs.align.

What the hand-eye odometry consumes: pyrealsense2 playback (not real time, so no frame is dropped),
`rs.align(rs.stream.depth)` on every frameset, colour returned as BGR uint8 on the depth pixel grid.
Reuses the playback workarounds of devices/realsense_recording.py (non-real-time set before start,
orderly stop before the device is freed) for librealsense 2.59.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from suregrip.devices.realsense_recording import (
    PLAY_ATTEMPTS,
    _check_file,
    _intrinsics,
    _start_playback,
    _stop,
    _unreadable,
    framesets,
    import_pyrealsense2,
)
from suregrip.devices.recording_index import depth_frame_numbers, missing_frames_error
from suregrip.errors import InputError
from suregrip.geometry import Intrinsics


@dataclass(frozen=True)
class RGBDFrame:
    """One aligned pair: bgr (H, W, 3) uint8 on the depth grid, depth (H, W) uint16 counts."""

    index: int
    frame_number: int
    t_s: float
    bgr: np.ndarray
    depth: np.ndarray
    intrinsics: Intrinsics


def _streams(rs, profile) -> set[str]:
    return {sp.stream_type().name for sp in profile.get_streams()}


def iter_rgbd_frames(path: str | Path, align: bool = True) -> Iterator[RGBDFrame]:
    """Yield the recording's depth + colour pairs in playback order (reads the file as it goes).

    Every depth frame the file's index lists must come out of playback: a playback that starts
    past the first ones (librealsense can drop them) is started again before anything is yielded,
    and a frame still missing is an InputError naming it, never a shorter sequence in silence.
    Framesets whose depth frame has no colour partner (the syncer's first sets can) are skipped;
    t_s is the depth timestamp relative to the first pair. align=False returns colour as recorded,
    for files whose colour already is on the depth grid: rs.align then still moves ~6 % of pixels
    by one pixel (librealsense rounds the projected pixel edges), and where depth is 0 it leaves
    colour black.
    """
    path = Path(path)
    _check_file(path)
    rs = import_pyrealsense2()
    expected, seen = None, set()
    for attempt in range(PLAY_ATTEMPTS):
        seen = set()
        try:
            pipe, profile, playback = _start_playback(rs, path, depth_only=False)
        except RuntimeError as exc:
            raise _unreadable(path, exc) from None
        try:
            kinds = _streams(rs, profile)
            if "depth" not in kinds or "color" not in kinds:
                raise InputError(f"{path}: an RGB-D recording needs depth and color streams; it holds: "
                                 f"{', '.join(sorted(kinds)) or 'nothing'}")
            expected = depth_frame_numbers(path) if expected is None else expected
            played = _pairs(rs, path, pipe, profile, playback, align, seen)
            first = next(played, None)
            if expected and expected[0] not in seen and attempt < PLAY_ATTEMPTS - 1:
                played.close()
                continue                               # started past the first frame: start again
            if first is None and not seen:
                raise InputError(f"{path}: the recording has depth and color streams but no frame pairs; "
                                 "record again")
            if first is not None:
                yield first
                yield from played
            break
        except RuntimeError as exc:
            raise _unreadable(path, exc) from None
        finally:
            _stop(rs, pipe, playback)
    missing = [n for n in expected or [] if n not in seen]
    if missing:
        raise missing_frames_error(path, missing, len(expected or []), PLAY_ATTEMPTS)


def _pairs(rs, path: Path, pipe, profile, playback, align: bool, seen: set[int]) -> Iterator[RGBDFrame]:
    """The aligned pairs of one playback; every depth frame number played goes into `seen`."""
    aligner = rs.align(rs.stream.depth) if align else None
    count, t0, intr = 0, None, None
    with closing(framesets(rs, path, pipe, playback)) as stream:
        for frameset in stream:
            depth_only = frameset.get_depth_frame()
            if depth_only:
                seen.add(int(depth_only.get_frame_number()))
            if not (depth_only and frameset.get_color_frame()):
                del depth_only, frameset
                continue
            del depth_only
            aligned = aligner.process(frameset) if aligner is not None else frameset
            depth, color = aligned.get_depth_frame(), aligned.get_color_frame()
            d = np.array(np.asanyarray(depth.get_data()), dtype=np.uint16, copy=True)
            rgb = np.asanyarray(color.get_data())
            bgr = np.ascontiguousarray(rgb[..., ::-1]) if rgb.ndim == 3 else rgb.copy()
            if bgr.shape[:2] != d.shape:
                raise InputError(f"{path}: colour {bgr.shape[:2]} is not on the depth grid {d.shape}; "
                                 "read with align=True")
            if intr is None:
                intr = _intrinsics(rs, profile, depth)
            stamp_s = depth.get_timestamp() / 1000.0
            number = int(depth.get_frame_number())
            t0 = stamp_s if t0 is None else t0
            del depth, color, aligned, frameset
            yield RGBDFrame(count, number, stamp_s - t0, bgr, d, intr)
            count += 1


@dataclass(frozen=True)
class RGBDRecording:
    """All pairs of a recording: bgr (n, H, W, 3), depth (n, H, W), t_s and frame_numbers (n,)."""

    bgr: np.ndarray
    depth: np.ndarray
    t_s: np.ndarray
    frame_numbers: np.ndarray
    intrinsics: Intrinsics

    def __len__(self) -> int:
        return len(self.t_s)


def read_rgbd_recording(path: str | Path, align: bool = True) -> RGBDRecording:
    """Every depth + colour pair of a .db3/.bag recording, colour aligned to depth (see iter_rgbd_frames)."""
    frames = list(iter_rgbd_frames(path, align))
    return RGBDRecording(np.stack([f.bgr for f in frames]), np.stack([f.depth for f in frames]),
                         np.array([f.t_s for f in frames]), np.array([f.frame_number for f in frames]),
                         frames[0].intrinsics)
