"""Write synthetic depth frames as a real RealSense recording, through pyrealsense2's own recorder.

Tests and demos use this as the camera peer. A .db3 is made by librealsense itself (software_device
+ recorder), so reading it back exercises exactly the playback code a camera-made file does.
librealsense 2.59 records only rosbag2 (.db3); it still plays ROS1 .bag files (what cameras and the
RealSense Viewer recorded before 2.59) but can no longer write them, so a .bag is written with the
`rosbags` library in librealsense's ROS1 layout (file version 3, the topics and message types of a
camera-made bag, same md5sums) and is then read by librealsense's own ROS1 reader.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from suregrip.devices.realsense_recording import SIMULATED_CAMERA_NAME, import_pyrealsense2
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
    """Record uint16 depth frames (z16, depth_units = intr.depth_units) to a .db3 or .bag file.

    Frame i gets frame number i and timestamp i * 1000 / fps ms. .db3 goes through pyrealsense2's
    recorder; compress=True stores its lossless compressedDepth (smaller, bit-exact on read-back).
    .bag is written as a ROS1 bag in librealsense's layout (compress is ignored: camera bags store
    raw images). An existing file is replaced. Returns the path.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".db3", ".bag"):
        raise InputError(f"{path}: a RealSense recording must end in .db3 (rosbag2) or .bag (ROS1)")
    if not path.parent.is_dir():
        raise InputError(f"{path}: folder {path.parent} does not exist; create it first")
    if not isinstance(intr, Intrinsics):
        raise InputError(
            f"{path}: intrinsics must be a suregrip.geometry.Intrinsics, got {type(intr).__name__}"
        )
    if isinstance(fps, bool) or not isinstance(fps, int | np.integer) or not 1 <= fps <= 1000:
        raise InputError(f"{path}: fps must be a whole number from 1 to 1000, got {fps!r}")
    data = _checked_frames(frames, intr, path)
    if suffix == ".bag":
        _write_ros1_bag(path, data, intr, int(fps))
        return path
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
    device.register_info(rs.camera_info.name, SIMULATED_CAMERA_NAME)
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
    stream.width, stream.height, stream.fps = intr.width, intr.height, fps
    stream.bpp, stream.fmt = 2, rs.format.z16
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


#: realsense_msgs/StreamInfo as librealsense defines it; its md5sum must be 311d7e24eac31bb87271d041bf70ff7d
_STREAM_INFO_MSG = "uint32 fps\nstring encoding\nbool is_recommended\n"
#: ros::TIME_MIN, where librealsense's ROS1 writer puts the static device description
_STATIC_NS = 1
#: frames start one second in: the reader only plays samples after TIME_MIN
_FIRST_FRAME_NS = 1_000_000_000


def _write_ros1_bag(path: Path, frames: list[np.ndarray], intr: Intrinsics, fps: int) -> None:
    """Write the ROS1 layout librealsense's ros_reader expects (ros_file_format.h, file version 3)."""
    try:
        from rosbags.rosbag1 import Writer
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    except ImportError as exc:
        raise InputError(
            f"{path}: writing ROS1 .bag needs the rosbags package ({exc}): `pip install rosbags`"
        ) from None

    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(get_types_from_msg(_STREAM_INFO_MSG, "realsense_msgs/msg/StreamInfo"))
    t = store.types

    def header(seq: int, stamp_ns: int):
        stamp = t["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
        return t["std_msgs/msg/Header"](seq=seq, stamp=stamp, frame_id="")

    kv = t["diagnostic_msgs/msg/KeyValue"]
    stream = "/device_0/sensor_0/Depth_0"
    camera_info = t["sensor_msgs/msg/CameraInfo"](
        header=header(0, 0), height=intr.height, width=intr.width, distortion_model="Brown Conrady",
        D=np.zeros(5), K=np.array([intr.fx, 0.0, intr.ppx, 0.0, intr.fy, intr.ppy, 0.0, 0.0, 1.0]),
        R=np.eye(3).reshape(-1), P=np.zeros(12), binning_x=0, binning_y=0,
        roi=t["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )
    static = [
        ("/file_version", "std_msgs/msg/UInt32", t["std_msgs/msg/UInt32"](data=3)),
        ("/device_0/info", "diagnostic_msgs/msg/KeyValue", kv(key="Name", value=SIMULATED_CAMERA_NAME)),
        ("/device_0/info", "diagnostic_msgs/msg/KeyValue", kv(key="Serial Number", value="0000000000")),
        ("/device_0/sensor_0/info", "diagnostic_msgs/msg/KeyValue", kv(key="Name", value="Stereo Module")),
        (f"{stream}/info", "realsense_msgs/msg/StreamInfo",
         t["realsense_msgs/msg/StreamInfo"](fps=fps, encoding="mono16", is_recommended=True)),
        (f"{stream}/info/camera_info", "sensor_msgs/msg/CameraInfo", camera_info),
        ("/device_0/sensor_0/option/Depth_Units/value", "std_msgs/msg/Float32",
         t["std_msgs/msg/Float32"](data=float(intr.depth_units))),
        ("/device_0/sensor_0/option/Depth_Units/description", "std_msgs/msg/String",
         t["std_msgs/msg/String"](data="Number of meters represented by a single depth unit")),
    ]
    path.unlink(missing_ok=True)  # rosbags only creates new bags
    connections: dict[str, object] = {}
    with Writer(path) as writer:

        def put(topic: str, msgtype: str, msg, time_ns: int) -> None:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(connections[topic], time_ns, store.serialize_ros1(msg, msgtype))

        for topic, msgtype, msg in static:
            put(topic, msgtype, msg, _STATIC_NS)
        for i, pixels in enumerate(frames):
            stamp_ns = i * 10**9 // fps
            image = t["sensor_msgs/msg/Image"](
                header=header(i, stamp_ns), height=intr.height, width=intr.width, encoding="mono16",
                is_bigendian=0, step=intr.width * 2,
                data=pixels.astype("<u2", copy=False).view(np.uint8).reshape(-1),
            )
            put(f"{stream}/image/data", "sensor_msgs/msg/Image", image, _FIRST_FRAME_NS + stamp_ns)
            put(f"{stream}/image/metadata", "diagnostic_msgs/msg/KeyValue",
                kv(key="timestamp_domain", value="Hardware Clock"), _FIRST_FRAME_NS + stamp_ns)
