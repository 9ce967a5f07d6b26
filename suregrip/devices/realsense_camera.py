"""The live RealSense D435i driver: rs.context -> query_devices -> rs.pipeline, as librealsense's examples do.

The pipeline path, not the sensor-level API, because a pyrealsense2 2.59.1 software_device can be
made to appear in a context (`suregrip.sim.realsense_device.SoftwareD435i.attach_to`), so the
tests open it through exactly the calls that open a USB camera: device choice by serial, mode
resolution, syncing depth with colour, recording. pyrealsense2 is imported on construction.
"""

from __future__ import annotations

import time
from pathlib import Path
from types import ModuleType

import numpy as np

from suregrip.devices.interfaces import DepthFrame, DeviceError
from suregrip.devices.realsense_recording import import_pyrealsense2
from suregrip.errors import InputError
from suregrip.geometry import CameraPose, Intrinsics

#: the first frameset after start may take this long (USB set-up, auto-exposure); librealsense's own default
_START_TIMEOUT_MS = 5000


def share_valid(depth: np.ndarray) -> float:
    """Share of pixels with a depth (RealSense reports invalid depth as 0): the Depth Quality Tool's fill rate."""
    depth = np.asarray(depth)
    return float(np.count_nonzero(depth)) / max(depth.size, 1)


def _f32(value: float) -> float:
    """librealsense stores float32: give back the shortest decimal of it (384.2, not 384.2000122)."""
    return float(np.format_float_positional(np.float32(value), unique=True, trim="0"))


def _info(rs: ModuleType, device, field) -> str | None:
    return device.get_info(field) if device.supports(field) else None


def _modes(rs: ModuleType, device, stream, fmt) -> set[tuple[int, int, int]]:
    """(width, height, fps) the device offers for one stream and format, over all its sensors."""
    modes = set()
    for sensor in device.query_sensors():
        for sp in sensor.get_stream_profiles():
            if sp.stream_type() == stream and sp.format() == fmt and sp.is_video_stream_profile():
                vp = sp.as_video_stream_profile()
                modes.add((vp.width(), vp.height(), sp.fps()))
    return modes


def _describe_modes(modes: set[tuple[int, int, int]]) -> str:
    """'1280x720 @ 6/15/30 fps; 640x480 @ 6/15/30/60/90 fps', largest first."""
    by_size: dict[tuple[int, int], list[int]] = {}
    for w, h, fps in modes:
        by_size.setdefault((w, h), []).append(fps)
    parts = [f"{w}x{h} @ {'/'.join(str(f) for f in sorted(fps))} fps"
             for (w, h), fps in sorted(by_size.items(), reverse=True)]
    return "; ".join(parts) or "none"


class RealSenseCamera:
    """A D435i streaming z16 depth (and, with color=True, RGB8 colour aligned to depth).

    Keyword arguments are the rig file's `realsense` camera fields; `context` (not in the rig file)
    is the rs.context to look for the camera in, e.g. one holding a software device in tests.
    """

    def __init__(
        self,
        serial: str | None = None,
        width: int = 640,
        height: int = 480,
        fps: int = 30,
        color: bool = False,
        timeout_ms: int = 1000,
        warmup_frames: int = 5,
        *,
        context=None,
    ) -> None:
        self.rs = rs = import_pyrealsense2()
        self.width, self.height, self.fps = int(width), int(height), int(fps)
        self.color, self.timeout_ms, self.warmup_frames = bool(color), int(timeout_ms), int(warmup_frames)
        self.pose: CameraPose | None = None
        self.last_color: np.ndarray | None = None
        self._ctx = context if context is not None else rs.context()
        self._pipe = self._profile = self._align = None
        self.serial = self._choose_device(None if serial is None else str(serial))
        self._start()
        try:
            self.intrinsics: Intrinsics = self._read_intrinsics()
            self._drop(self.warmup_frames)
        except BaseException:
            self.close()
            raise

    # --- opening -----------------------------------------------------------------------------

    def _error(self, cause: str) -> DeviceError:
        return DeviceError(f"RealSense camera s/n {self.serial}", None, cause)

    def _choose_device(self, serial: str | None) -> str:
        """Find the camera, check it offers the mode, return its serial; no device object is kept."""
        rs = self.rs
        devices = list(self._ctx.query_devices())
        serials = [_info(rs, d, rs.camera_info.serial_number) or "?" for d in devices]
        if not devices:
            raise DeviceError("RealSense camera" if serial is None else f"RealSense camera s/n {serial}", None,
                              "no RealSense camera found: check the USB 3 cable, `rs-enumerate-devices`")
        if serial is None:
            index = 0
        elif serial in serials:
            index = serials.index(serial)
        else:
            raise DeviceError(f"RealSense camera s/n {serial}", None,
                              f"not connected; the RealSense cameras found have serial numbers "
                              f"{', '.join(serials)}: set `serial:` in the rig file to one of them")
        self.serial = serials[index]
        self._check_mode(devices[index])
        return self.serial

    def _check_mode(self, device) -> None:
        rs = self.rs
        want = (self.width, self.height, self.fps)
        usb = _info(rs, device, rs.camera_info.usb_type_descriptor)
        on_usb2 = f" (the camera is on USB {usb}: use a USB 3 port and cable)" if usb and usb.startswith("2") else ""
        depth_modes = _modes(rs, device, rs.stream.depth, rs.format.z16)
        if want not in depth_modes:
            raise self._error(f"depth mode {self.width}x{self.height} @ {self.fps} fps (z16) is not supported"
                              f"{on_usb2}; the camera offers {_describe_modes(depth_modes)}")
        if self.color:
            color_modes = _modes(rs, device, rs.stream.color, rs.format.rgb8)
            if want not in color_modes:
                raise self._error(f"colour mode {self.width}x{self.height} @ {self.fps} fps (rgb8) is not "
                                  f"supported{on_usb2}; set color: false or a mode it offers: "
                                  f"{_describe_modes(color_modes)}")

    def _config(self):
        rs = self.rs
        cfg = rs.config()
        cfg.enable_device(self.serial)
        cfg.enable_stream(rs.stream.depth, self.width, self.height, rs.format.z16, self.fps)
        if self.color:
            cfg.enable_stream(rs.stream.color, self.width, self.height, rs.format.rgb8, self.fps)
        return cfg

    def _start(self) -> None:
        rs = self.rs
        pipe = rs.pipeline(self._ctx)
        try:
            self._profile = pipe.start(self._config())
        except RuntimeError as exc:
            raise self._error(f"could not start streaming ({' '.join(str(exc).split())}); is another program "
                              "(RealSense Viewer, a ROS node) using the camera?") from None
        self._pipe = pipe
        self._align = rs.align(rs.stream.depth) if self.color else None
        self._first_frame_pending = True

    def _read_intrinsics(self) -> Intrinsics:
        """Intrinsics of the depth stream as started; depth units from the depth sensor's scale."""
        rs = self.rs
        ri = self._profile.get_stream(rs.stream.depth).as_video_stream_profile().get_intrinsics()
        sensor = self._profile.get_device().first_depth_sensor()
        if sensor.supports(rs.option.depth_units):
            units = sensor.get_depth_scale()
        else:  # without the option get_depth_scale() answers a default, while the frames know better
            frameset = self._next_frameset()
            units = frameset.get_depth_frame().get_units()
            del frameset
        return Intrinsics(width=int(ri.width), height=int(ri.height), fx=_f32(ri.fx), fy=_f32(ri.fy),
                          ppx=_f32(ri.ppx), ppy=_f32(ri.ppy), depth_units=_f32(units))

    # --- frames ------------------------------------------------------------------------------

    def _next_frameset(self):
        """The next frameset holding depth (and colour, when enabled), or a DeviceError after timeout_ms.

        librealsense's syncer may hand out a frameset with only one stream (the first one, often):
        such framesets are skipped, within the same deadline.
        """
        if self._pipe is None:
            raise self._error("the camera is closed")
        limit_ms = max(self.timeout_ms, _START_TIMEOUT_MS) if self._first_frame_pending else self.timeout_ms
        deadline = time.monotonic() + limit_ms / 1000.0
        while True:
            left_ms = int((deadline - time.monotonic()) * 1000.0)
            if left_ms <= 0:
                break
            try:
                ok, frameset = self._pipe.try_wait_for_frames(left_ms)
            except RuntimeError as exc:
                raise self._error(f"streaming failed ({' '.join(str(exc).split())})") from None
            if not ok:
                break
            if frameset.get_depth_frame() and (not self.color or frameset.get_color_frame()):
                self._first_frame_pending = False
                return frameset
            del frameset
        raise self._error(f"no frame within timeout_ms ({limit_ms} ms): check the USB 3 cable and power, "
                          "and that no other program streams from the camera")

    def _drop(self, n: int) -> None:
        for _ in range(n):
            frameset = self._next_frameset()
            del frameset

    def _take(self) -> DepthFrame:
        """One frame, copied out of librealsense's memory (it recycles frames once the pipeline stops)."""
        frameset = self._next_frameset()
        if self._align is not None:
            frameset = self._align.process(frameset)
            color = frameset.get_color_frame()
            self.last_color = np.array(np.asanyarray(color.get_data()), dtype=np.uint8, copy=True)
            del color
        depth = frameset.get_depth_frame()
        out = DepthFrame(t_s=depth.get_timestamp() / 1000.0,
                         depth=np.array(np.asanyarray(depth.get_data()), dtype=np.uint16, copy=True))
        del depth, frameset
        return out

    def capture(self, n: int) -> list[DepthFrame]:
        """The next n depth frames, t_s from the camera's frame timestamps; colour of the last in last_color."""
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
            raise InputError(f"RealSense camera s/n {self.serial}: capture needs a whole number of frames >= 0, "
                             f"got {n!r}")
        return [self._take() for _ in range(int(n))]

    # --- people ------------------------------------------------------------------------------

    def identify(self) -> str:
        """'Intel RealSense D435I s/n 123456789012 fw 5.16.0.1 USB 3.2', from what the camera reports."""
        rs = self.rs
        if self._profile is None:
            return f"Intel RealSense s/n {self.serial} (closed)"
        device = self._profile.get_device()
        name = _info(rs, device, rs.camera_info.name) or "Intel RealSense"
        parts = [name, f"s/n {self.serial}"]
        firmware = _info(rs, device, rs.camera_info.firmware_version)
        if firmware:
            parts.append(f"fw {firmware}")
        usb = _info(rs, device, rs.camera_info.usb_type_descriptor)
        if usb:
            parts.append(f"USB {usb}")
        return " ".join(parts)

    def settings(self) -> dict:
        """Serial, mode, intrinsics and depth units as started (no I/O)."""
        return {"driver": "realsense", "serial": self.serial, "width": self.width, "height": self.height,
                "fps": self.fps, "format": "z16", "color": self.color, "intrinsics": self.intrinsics.to_dict(),
                "depth_units_m": float(self.intrinsics.depth_units)}

    def check(self) -> dict:
        """What the rig check prints: identity, intrinsics and the share of valid pixels of one frame."""
        frame = self.capture(1)[0]
        return {"identity": self.identify(), "intrinsics": self.intrinsics.to_dict(),
                "valid_share": round(share_valid(frame.depth), 4)}

    # --- recording ---------------------------------------------------------------------------

    def record(self, out_path: str | Path, n_frames: int, *, compress: bool = True) -> list[DepthFrame]:
        """Record the live stream to a .db3 with librealsense's recorder while capturing n_frames; return them.

        The recorder attaches to the device that is already streaming, so nothing restarts (exposure
        stays settled). It records every stream the camera gives (colour unaligned, as captured) and
        the device's info, options and calibration; depth compression is lossless. It writes frames
        as they reach the sensor: the file holds every frame the camera sent while recording, so the
        returned frames and any the pipeline dropped for a slow caller, plus a few at either end (those
        that came while the recorder was hooked in or let go). An existing file is replaced.
        """
        path = self._recording_path(out_path)
        if isinstance(n_frames, bool) or not isinstance(n_frames, int | np.integer) or n_frames < 1:
            raise InputError(f"{path}: record at least one frame, got {n_frames!r}")
        if self._pipe is None:
            raise self._error("the camera is closed")
        path.unlink(missing_ok=True)
        try:
            recorder = self.rs.recorder(str(path), self._profile.get_device(), bool(compress))
        except RuntimeError as exc:
            raise self._error(f"could not record to {path} ({' '.join(str(exc).split())})") from None
        try:
            self._skip_unrecorded()
            frames = self.capture(int(n_frames))
        finally:
            # the recorder flushes and closes the database only when it is destroyed
            del recorder
        if not path.is_file():
            raise self._error(f"the recorder reported no error but wrote no file {path}")
        return frames

    def _skip_unrecorded(self) -> None:
        """Drop what reached the sensor before the recorder hooked in: the queued framesets, and the one
        the syncer may be completing (its depth came before the recorder, its colour after)."""
        while self._pipe.poll_for_frames():
            pass
        self._drop(1)

    @staticmethod
    def _recording_path(out_path: str | Path) -> Path:
        path = Path(out_path)
        if path.suffix.lower() != ".db3":
            raise InputError(f"{path}: a live RealSense records to rosbag2 only: give a path ending in .db3 "
                             f"(got '{path.suffix}'; librealsense 2.59 no longer writes ROS1 .bag)")
        if not path.parent.is_dir():
            raise InputError(f"{path}: folder {path.parent} does not exist; create it first")
        return path

    # --- closing -----------------------------------------------------------------------------

    def close(self) -> None:
        """Stop streaming (idempotent)."""
        pipe, self._pipe = self._pipe, None
        self._align = None
        if pipe is not None:
            try:
                pipe.stop()
            except RuntimeError:
                pass
        self._profile = None

    def __enter__(self) -> RealSenseCamera:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
