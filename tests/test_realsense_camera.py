"""The live RealSense driver against pyrealsense2's own software device, in a context like a USB camera.

No mocks: the driver finds the software D435i through rs.context().query_devices(), opens it with
rs.pipeline, aligns with rs.align and records with rs.recorder; frames are fed by a thread at fps.
"""

from __future__ import annotations

import sys

import numpy as np
import pyrealsense2 as rs
import pytest

from suregrip.devices.interfaces import Camera, DeviceError
from suregrip.devices.realsense_camera import RealSenseCamera, share_valid
from suregrip.devices.realsense_recording import count_depth_frames, read_recording
from suregrip.errors import InputError, SureGripError
from suregrip.geometry import Intrinsics
from suregrip.sim.realsense_device import SoftwareD435i, rendered_frames
from tests.conftest import fig7

SERIAL_A, SERIAL_B, SERIAL_C = "123456789012", "210987654321", "333333333333"
INTR_A = Intrinsics(640, 480, 384.2, 384.1, 319.5, 236.4, 0.001)
INTR_B = Intrinsics(640, 480, 421.7, 421.3, 318.9, 241.6, 0.0001)
#: the colour camera's principal point 10 px right of depth's, no baseline: colour(u + 10) lands on depth(u)
COLOR_SHIFT_PX = 10


def sw_context():
    """A context that lists software devices only: a camera plugged into the test machine stays out."""
    return rs.context('{"device-mask": 256}')


@pytest.fixture(scope="module")
def bench():
    """Two D435i-like software devices (different serials, intrinsics, frames) and one with colour."""
    ctx = sw_context()
    a = SoftwareD435i(SERIAL_A, rendered_frames(4, seed=0, scene=fig7()), INTR_A)
    b = SoftwareD435i(SERIAL_B, rendered_frames(4, seed=10, scene=fig7()), INTR_B)
    color_intr = Intrinsics(640, 480, INTR_A.fx, INTR_A.fy, INTR_A.ppx + COLOR_SHIFT_PX, INTR_A.ppy)
    c = SoftwareD435i(SERIAL_C, rendered_frames(2, seed=20, scene=fig7()), INTR_A,
                      color=True, color_intrinsics=color_intr)
    devices = {d.serial: d.attach_to(ctx).start() for d in (a, b, c)}
    yield ctx, devices
    for d in devices.values():
        d.close()


def open_camera(ctx, serial, **kw) -> RealSenseCamera:
    kw.setdefault("warmup_frames", 1)
    return RealSenseCamera(serial, context=ctx, **kw)


def assert_one_line(exc: BaseException) -> str:
    text = str(exc)
    assert "\n" not in text and isinstance(exc, SureGripError)
    return text


def test_serial_chooses_among_two_cameras_in_one_context(bench):
    ctx, devices = bench
    assert {d.get_info(rs.camera_info.serial_number) for d in ctx.query_devices()} == set(devices)
    for serial in (SERIAL_A, SERIAL_B):
        with open_camera(ctx, serial) as cam:
            assert cam.serial == serial
            frame = cam.capture(1)[0]
            np.testing.assert_array_equal(frame.depth, devices[serial].expected_depth(frame.t_s))


def test_no_serial_takes_the_first_camera_found(bench):
    ctx, _ = bench
    first = ctx.query_devices()[0].get_info(rs.camera_info.serial_number)
    with open_camera(ctx, None) as cam:
        assert cam.serial == first and isinstance(cam, Camera) and cam.pose is None


def test_wrong_serial_lists_the_serials_that_are_there(bench):
    ctx, _ = bench
    with pytest.raises(DeviceError) as err:
        open_camera(ctx, "999999999999")
    text = assert_one_line(err.value)
    assert "999999999999" in text and "not connected" in text
    assert all(s in text for s in (SERIAL_A, SERIAL_B, SERIAL_C))


def test_no_camera_says_check_the_cable():
    with pytest.raises(DeviceError, match=r"no RealSense camera found: check the USB 3 cable, `rs-enumerate-devices`"):
        RealSenseCamera(context=sw_context())
    with pytest.raises(DeviceError, match=r"s/n 123456789.*no RealSense camera found"):    # the one the rig names
        RealSenseCamera(serial="123456789", context=sw_context())


def test_intrinsics_and_depth_units_come_from_the_stream(bench):
    ctx, _ = bench
    for serial, want in ((SERIAL_A, INTR_A), (SERIAL_B, INTR_B)):
        with open_camera(ctx, serial) as cam:
            assert cam.intrinsics == want  # exact: float32 read back as its shortest decimal


def test_unsupported_mode_lists_the_supported_depth_modes(bench):
    ctx, _ = bench
    with pytest.raises(DeviceError) as err:
        open_camera(ctx, SERIAL_A, width=1280, height=720, fps=30)
    text = assert_one_line(err.value)
    assert SERIAL_A in text and "1280x720 @ 30 fps (z16) is not supported" in text and "640x480 @ 30 fps" in text
    with pytest.raises(DeviceError, match=r"colour mode 640x480 @ 30 fps \(rgb8\) is not supported"):
        open_camera(ctx, SERIAL_A, color=True)


def test_capture_returns_the_fed_frames_bit_exact_with_increasing_timestamps(bench):
    ctx, devices = bench
    device = devices[SERIAL_B]
    with open_camera(ctx, SERIAL_B, warmup_frames=5) as cam:
        frames = cam.capture(6)
    assert len(frames) == 6
    for f in frames:
        assert f.depth.dtype == np.uint16 and f.depth.shape == (480, 640) and f.depth.flags.owndata
        np.testing.assert_array_equal(f.depth, device.expected_depth(f.t_s))
    numbers = [device.frame_number(f.t_s) for f in frames]
    assert np.all(np.diff(numbers) > 0)
    t = np.array([f.t_s for f in frames])
    np.testing.assert_allclose(t, np.array(numbers) / device.fps, atol=1e-6)  # ms -> s
    assert len({f.depth.tobytes() for f in frames[:4]}) > 1  # the frames really differ


def pixel_offset(coordinate_mod_256: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Signed offset (-128..127) of the colour pixel a colour_pattern channel names from the depth pixel."""
    return (coordinate_mod_256.astype(int) - at + 128) % 256 - 128


def test_colour_is_aligned_to_depth(bench):
    ctx, devices = bench
    device = devices[SERIAL_C]
    with open_camera(ctx, SERIAL_C, color=True) as cam:
        assert cam.last_color is None or cam.last_color.shape == (480, 640, 3)
        frame = cam.capture(2)[-1]
        color = cam.last_color
    assert color.dtype == np.uint8 and color.shape == (480, 640, 3)
    depth = frame.depth
    np.testing.assert_array_equal(depth, device.expected_depth(frame.t_s))
    v, u = np.mgrid[0:480, 0:640]
    # away from the top rows (align's corner projection clips there) and the right edge (no colour beyond)
    inner = (v >= 8) & (u < 640 - COLOR_SHIFT_PX) & (depth > 0)
    # which colour pixel landed on each depth pixel: 10 px to the right, give or take align's rounding
    # of pixel corners that project to exactly x.5 (a few per cent, off by one)
    du = pixel_offset(color[..., 0][inner], u[inner])
    dv = pixel_offset(color[..., 1][inner], v[inner])
    assert np.all(np.abs(du - COLOR_SHIFT_PX) <= 1) and np.mean(du == COLOR_SHIFT_PX) > 0.9
    assert np.all(np.abs(dv) <= 1) and np.mean(dv == 0) > 0.9
    # the colour came with this very depth frame
    assert np.all(color[..., 2][inner] == device.frame_number(frame.t_s) % 256)
    assert np.all(color[depth == 0] == 0)  # no depth, nothing to align to
    assert np.any(depth == 0)


def test_stalled_camera_raises_naming_the_serial_and_recovers():
    ctx = sw_context()
    with SoftwareD435i("424242424242", rendered_frames(1, scene=fig7())).attach_to(ctx).start() as device:
        with open_camera(ctx, "424242424242", timeout_ms=200) as cam:
            cam.capture(1)
            device.stop_delivering()
            with pytest.raises(DeviceError) as err:
                cam.capture(20)  # frames still queued come first, then the stall
            text = assert_one_line(err.value)
            # the limit it waited for is in the message: timeout_ms, not the 5000 ms start-up allowance
            assert "424242424242" in text and "no frame within timeout_ms (200 ms)" in text
            device.resume_delivering()
            assert len(cam.capture(2)) == 2


def test_record_writes_a_db3_that_playback_reads_back_bit_exact(bench, tmp_path):
    ctx, devices = bench
    device = devices[SERIAL_B]
    path = tmp_path / "live.db3"
    with open_camera(ctx, SERIAL_B) as cam:
        frames = cam.record(path, 4)
        assert len(cam.capture(1)) == 1  # still streaming after the recorder let go
        intr_live = cam.intrinsics
    assert path.read_bytes()[:16] == b"SQLite format 3\0" and len(frames) == 4
    numbers = [device.frame_number(f.t_s) for f in frames]
    span = numbers[-1] - numbers[0] + 1  # 4, unless the pipeline dropped a frame the test was slow to take
    n = count_depth_frames(path)
    assert span <= n <= span + 3
    recorded = [read_recording(path, i) for i in range(n)]
    assert all(intr == intr_live == INTR_B for _, intr in recorded)
    start = next(i for i, (image, _) in enumerate(recorded) if np.array_equal(image, frames[0].depth))
    for f, number in zip(frames, numbers, strict=True):  # the returned frames, in the file, where they belong
        np.testing.assert_array_equal(recorded[start + number - numbers[0]][0], f.depth)
    first_number = numbers[0] - start
    for k, (image, _) in enumerate(recorded):  # and the file holds consecutive camera frames, nothing else
        np.testing.assert_array_equal(image, device.frames[(first_number + k) % len(device.frames)])


def test_record_with_colour_keeps_depth_readable(bench, tmp_path):
    ctx, devices = bench
    with open_camera(ctx, SERIAL_C, color=True) as cam:
        frames = cam.record(tmp_path / "rgbd.db3", 2)
    image, intr = read_recording(tmp_path / "rgbd.db3", 0)
    assert intr == INTR_A and count_depth_frames(tmp_path / "rgbd.db3") >= 2
    assert any(np.array_equal(image, f) for f in devices[SERIAL_C].frames) and len(frames) == 2


@pytest.mark.parametrize("name, match", [("live.bag", r"ending in \.db3"), ("live", r"ending in \.db3"),
                                         ("missing/live.db3", "does not exist")])
def test_record_needs_a_db3_path_in_an_existing_folder(bench, tmp_path, name, match):
    ctx, _ = bench
    with open_camera(ctx, SERIAL_A, warmup_frames=0) as cam:
        with pytest.raises(InputError, match=match) as err:
            cam.record(tmp_path / name, 2)
    assert_one_line(err.value)
    assert list(tmp_path.iterdir()) == []


def test_identify_and_check(bench):
    ctx, devices = bench
    with open_camera(ctx, SERIAL_A) as cam:
        identity = cam.identify()
        report = cam.check()
    assert identity == f"Intel RealSense D435I (suregrip-peer) s/n {SERIAL_A} fw 5.16.0.1" == report["identity"]
    shares = [share_valid(f) for f in devices[SERIAL_A].frames]
    assert report["intrinsics"] == INTR_A.to_dict()
    assert min(shares) - 1e-4 <= report["valid_share"] <= max(shares) + 1e-4 and 0.9 < report["valid_share"] < 1


def test_share_valid_counts_non_zero_pixels():
    depth = np.zeros((4, 5), np.uint16)
    depth[:2] = 400
    assert share_valid(depth) == 0.5 and share_valid(np.zeros((0, 0))) == 0.0


def test_close_is_idempotent_and_a_closed_camera_says_so(bench):
    ctx, _ = bench
    cam = open_camera(ctx, SERIAL_A, warmup_frames=0)
    cam.close()
    cam.close()
    with pytest.raises(DeviceError, match=rf"s/n {SERIAL_A}: the camera is closed"):
        cam.capture(1)
    with open_camera(ctx, SERIAL_A, warmup_frames=0) as cam, pytest.raises(InputError, match="whole number"):
        cam.capture(-1)


def test_pyrealsense2_missing_gives_install_advice(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # makes `import pyrealsense2` fail
    with pytest.raises(InputError, match=r"pip install pyrealsense2.*libusb"):
        RealSenseCamera()
