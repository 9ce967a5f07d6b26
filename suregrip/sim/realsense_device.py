"""A software D435i: pyrealsense2's own software_device, fed rendered depth frames at the stream fps.

The live-camera driver is tested against it through the very calls that open a real camera
(`rs.context` -> `query_devices` -> `rs.pipeline`), so this peer must sit inside a context:
`attach_to(ctx)` puts it there (see `_keep_registered` for the librealsense 2.59 quirk that needs).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from types import ModuleType

import numpy as np

from suregrip.devices.realsense_recording import import_pyrealsense2
from suregrip.geometry import Intrinsics

#: firmware string a D435i of 2024 reports; only shown by identify()
D435I_FIRMWARE = "5.16.0.1"
#: what librealsense names a D435i (camera_info.name), plus the peer token: camera_info is free text that
#: a software_device sets itself (hardware.md C), and a peer says there that it is one (ASSUMED: no real
#: camera's name holds `suregrip-peer`)
D435I_NAME = "Intel RealSense D435I (suregrip-peer)"


def rendered_frames(n: int = 4, seed: int = 0, scene=None) -> list[np.ndarray]:
    """n distinct noisy z16 frames of a rendered scene (the paper's Fig. 7 wall by default)."""
    from suregrip.sim.noise import D435iNoise
    from suregrip.sim.scenes import fig7_scene

    scene = scene if scene is not None else fig7_scene()
    return [scene.frame(D435iNoise(), seed=seed + i) for i in range(n)]


def color_pattern(intr: Intrinsics, frame_number: int) -> np.ndarray:
    """An RGB8 image whose pixels say where they are: R = u mod 256, G = v mod 256, B = frame mod 256.

    After alignment a test can read off which colour pixel landed on each depth pixel.
    """
    v, u = np.mgrid[0:intr.height, 0:intr.width]
    b = np.full_like(u, frame_number % 256)
    return np.ascontiguousarray(np.dstack([u % 256, v % 256, b]).astype(np.uint8))


def _rs_intrinsics(rs: ModuleType, intr: Intrinsics):
    ri = rs.intrinsics()
    ri.width, ri.height = intr.width, intr.height
    ri.fx, ri.fy, ri.ppx, ri.ppy = intr.fx, intr.fy, intr.ppx, intr.ppy
    ri.model = rs.distortion.brown_conrady
    ri.coeffs = [0.0] * 5
    return ri


def _video_stream(rs: ModuleType, kind, uid: int, intr: Intrinsics, fps: int, fmt, bpp: int):
    vs = rs.video_stream()
    vs.type, vs.index, vs.uid = kind, 0, uid
    vs.width, vs.height, vs.fps, vs.bpp, vs.fmt = intr.width, intr.height, fps, bpp, fmt
    vs.intrinsics = _rs_intrinsics(rs, intr)
    return vs


class SoftwareD435i:
    """A D435i-shaped software_device streaming `frames` (cycled) from a thread at `fps`.

    Frame i carries frame number i, timestamp i * 1000 / fps ms (hardware clock) and depth
    `frames[i % len(frames)]`; with color=True an RGB8 `color_pattern` frame of the same number
    and timestamp. `stop_delivering()` keeps the device streaming but sends nothing (a stalled
    camera); `resume_delivering()` carries on. Close the camera that uses it before `close()`.
    """

    def __init__(
        self,
        serial: str = "000000000001",
        frames: Sequence[np.ndarray] | None = None,
        intrinsics: Intrinsics | None = None,
        fps: int = 30,
        *,
        color: bool = False,
        color_intrinsics: Intrinsics | None = None,
        name: str = D435I_NAME,
        firmware: str = D435I_FIRMWARE,
    ) -> None:
        self.rs = rs = import_pyrealsense2()
        self.serial, self.fps = serial, int(fps)
        self.intrinsics = intrinsics or Intrinsics.d435i_640x480()
        self.color_intrinsics = color_intrinsics or self.intrinsics
        self.frames = [np.ascontiguousarray(f, dtype=np.uint16) for f in (frames or rendered_frames())]
        for f in self.frames:
            if f.shape != (self.intrinsics.height, self.intrinsics.width):
                raise ValueError(f"frame shape {f.shape} does not match the intrinsics "
                                 f"{self.intrinsics.height}x{self.intrinsics.width}")
        self.device = rs.software_device()
        for info, value in ((rs.camera_info.name, name), (rs.camera_info.serial_number, serial),
                            (rs.camera_info.firmware_version, firmware),
                            (rs.camera_info.product_line, "D400")):
            self.device.register_info(info, value)
        self.depth_sensor = self.device.add_sensor("Stereo Module")
        self.depth_profile = self.depth_sensor.add_video_stream(
            _video_stream(rs, rs.stream.depth, 0, self.intrinsics, self.fps, rs.format.z16, 2))
        self.depth_sensor.add_read_only_option(rs.option.depth_units, float(self.intrinsics.depth_units))
        self.color_sensor = self.color_profile = None
        if color:
            self.color_sensor = self.device.add_sensor("RGB Camera")
            self.color_profile = self.color_sensor.add_video_stream(
                _video_stream(rs, rs.stream.color, 1, self.color_intrinsics, self.fps, rs.format.rgb8, 3))
            identity = rs.extrinsics()
            identity.rotation, identity.translation = [1, 0, 0, 0, 1, 0, 0, 0, 1], [0, 0, 0]
            self.depth_profile.register_extrinsics_to(self.color_profile, identity)
        self.device.create_matcher(rs.matchers.default)
        self._kept: list = []
        self._delivering = threading.Event()
        self._delivering.set()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.frames_sent = 0

    def attach_to(self, ctx) -> SoftwareD435i:
        """Make the device show up in ctx.query_devices(), as a plugged-in camera does."""
        self._keep_registered(ctx)
        serials = [d.get_info(self.rs.camera_info.serial_number) for d in ctx.query_devices()]
        if self.serial not in serials:
            raise RuntimeError(f"software device {self.serial} did not show up in the context (it lists {serials})")
        return self

    def _keep_registered(self, ctx) -> None:
        """`software_device.add_to(ctx)`, and hold the context's entry for the device alive.

        In 2.59.1 the context keeps only a weak reference to the device_info that add_to creates,
        and nothing else owns it: query_devices() never lists the device (and a second add_to is
        accepted as if the first had not happened). The devices-changed callback receives a list
        that owns that info; keeping the list keeps the device listed, so pipelines can find it.
        Replaces any devices-changed callback set on ctx; it runs synchronously inside add_to.
        """
        ctx.set_devices_changed_callback(lambda event: self._kept.append(event.get_new_devices()))
        self.device.add_to(ctx)

    def start(self) -> SoftwareD435i:
        """Start sending frames at fps from a daemon thread (frames go nowhere until a sensor is opened)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name=f"SoftwareD435i {self.serial}", daemon=True)
            self._thread.start()
        return self

    def stop_delivering(self) -> None:
        self._delivering.clear()

    def resume_delivering(self) -> None:
        self._delivering.set()

    def close(self) -> None:
        """Stop the feeding thread (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def __enter__(self) -> SoftwareD435i:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def expected_depth(self, t_s: float) -> np.ndarray:
        """The depth image sent with timestamp t_s."""
        return self.frames[self.frame_number(t_s) % len(self.frames)]

    def frame_number(self, t_s: float) -> int:
        return int(round(t_s * self.fps))

    def _run(self) -> None:
        period_s = 1.0 / self.fps
        next_s = time.monotonic()
        i = 0
        while not self._stop.is_set():
            if self._delivering.is_set():
                self._send(i)
                i += 1
                self.frames_sent = i
            next_s += period_s
            self._stop.wait(max(0.0, next_s - time.monotonic()))

    def _send(self, i: int) -> None:
        rs = self.rs
        t_ms = i * 1000.0 / self.fps
        frame = rs.software_video_frame()
        frame.pixels = self.frames[i % len(self.frames)]
        frame.bpp, frame.stride = 2, self.intrinsics.width * 2
        frame.timestamp, frame.domain, frame.frame_number = t_ms, rs.timestamp_domain.hardware_clock, i
        frame.profile = self.depth_profile.as_video_stream_profile()
        frame.depth_units = float(self.intrinsics.depth_units)
        self.depth_sensor.on_video_frame(frame)
        if self.color_sensor is not None:
            color = rs.software_video_frame()
            color.pixels = color_pattern(self.color_intrinsics, i)
            color.bpp, color.stride = 3, self.color_intrinsics.width * 3
            color.timestamp, color.domain, color.frame_number = t_ms, rs.timestamp_domain.hardware_clock, i
            color.profile = self.color_profile.as_video_stream_profile()
            self.color_sensor.on_video_frame(color)
