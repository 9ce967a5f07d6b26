"""What a RealSense recording holds, read from the bag's own index (rosbags), not from playback.

librealsense playback can drop the first frames of a file (the player starts before the
non-real-time flag takes hold), and nothing in its API says so. The index tells how many depth
frames the file holds and their numbers, so a reader can count what playback delivered against it.

Frame numbers, as librealsense 2.59 plays them back (checked on files it wrote and on ROS1 bags in
its layout, ros_file_format.h, file version 3):
- rosbag2 (.db3): the `Frame number=N;` entry of each frame's `…/Depth_0/image/metadata` String
  (the frames themselves are `…/image/data`, or `…/image/data/compressedDepth` when compressed);
- ROS1 (.bag): the `seq` of each `…/Depth_0/image/data` Image header (the first uint32 of the
  serialised message, ROS1 serialisation).
"""

from __future__ import annotations

import functools
import re
from pathlib import Path

from suregrip.errors import InputError

_DEPTH_DATA = re.compile(r"^/device_\d+/sensor_\d+/Depth_\d+/image/data(?:/compressedDepth)?$")
_DEPTH_META = re.compile(r"^/device_\d+/sensor_\d+/Depth_\d+/image/metadata$")
_FRAME_NUMBER = re.compile(r"(?:^|;)Frame number=(\d+)(?:;|$)")


def depth_frame_numbers(path: Path) -> list[int]:
    """The numbers of the depth frames the recording holds, in file order; InputError if unreadable.

    Opening a bag's index costs ~0.2 s, so it is read once per version of a file (path, size, mtime):
    reading a recording frame by frame asks again for every frame.
    """
    stat = path.stat()
    return list(_frame_numbers(str(path.resolve()), stat.st_size, stat.st_mtime_ns))


@functools.lru_cache(maxsize=16)
def _frame_numbers(path_text: str, size: int, mtime_ns: int) -> tuple[int, ...]:
    return tuple(_read_frame_numbers(Path(path_text)))


def _read_frame_numbers(path: Path) -> list[int]:
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError as exc:
        raise InputError(f"{path}: counting the frames of a recording needs rosbags ({exc}): "
                         "`pip install rosbags`") from None
    ros1 = path.suffix.lower() == ".bag"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    try:
        with AnyReader([path], default_typestore=store) as reader:
            if ros1:
                data = [c for c in reader.connections if _DEPTH_DATA.match(c.topic)]
                return [int.from_bytes(raw[:4], "little") for _, _, raw in reader.messages(connections=data)]
            data_count = sum(c.msgcount for c in reader.connections if _DEPTH_DATA.match(c.topic))
            meta = [c for c in reader.connections if _DEPTH_META.match(c.topic)]
            numbers = []
            for conn, _, raw in reader.messages(connections=meta):
                found = _FRAME_NUMBER.search(reader.deserialize(raw, conn.msgtype).data)
                if found:
                    numbers.append(int(found.group(1)))
    except Exception as exc:  # rosbags raises its own error classes per format; all mean the same here
        raise InputError(f"{path}: cannot read the recording's index ({type(exc).__name__}: "
                         f"{' '.join(str(exc).split())[:200]}); the file may be incomplete or damaged") from None
    if data_count > len(numbers):                    # frames without a numbered metadata entry: positions
        numbers = list(range(data_count))
    return numbers


def missing_frames_error(path: Path, missing: list[int], total: int, attempts: int) -> InputError:
    """One line naming the file and the frames (of `total` it holds) that playback did not deliver."""
    shown = ", ".join(map(str, missing[:20])) + (f" and {len(missing) - 20} more" if len(missing) > 20 else "")
    return InputError(
        f"{path}: playback did not deliver {len(missing)} of the {total} depth frames the file holds "
        f"({attempts} tries); missing frame numbers: {shown}. Read it again, or re-record it if this repeats"
    )
