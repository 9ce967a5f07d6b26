"""RealSense recordings: write with pyrealsense2's software device + recorder (.db3) or in the ROS1
layout (.bag), read back through pyrealsense2's own playback. No mocks of pyrealsense2."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from suregrip.devices.realsense_recording import count_depth_frames, read_recording
from suregrip.errors import InputError
from suregrip.geometry import Intrinsics
from suregrip.sim.recording import write_recording

INTR = Intrinsics(640, 480, 384.2, 384.2, 319.5, 236.4, 0.001)


def synthetic_frames(n: int = 3) -> list[np.ndarray]:
    """A wall plane at 450 mm, a 60 mm bump that moves per frame, and a band of holes (zeros)."""
    v, u = np.mgrid[0:INTR.height, 0:INTR.width]
    frames = []
    for i in range(n):
        cu, cv = 200 + 120 * i, 150 + 80 * i
        r2 = (u - cu) ** 2 + (v - cv) ** 2
        depth = np.full((INTR.height, INTR.width), 450.0) - 60.0 * np.exp(-r2 / (2 * 30.0**2))
        frame = np.round(depth + 0.01 * u).astype(np.uint16)  # slight tilt: no two pixels rows alike
        frame[40 + 30 * i: 50 + 30 * i, 100:300] = 0
        frame[0, i] = 0
        frames.append(frame)
    assert all(not np.array_equal(frames[0], f) for f in frames[1:])
    return frames


FRAMES = synthetic_frames()

# (suffix, compress): .db3 through rs.recorder (compressed by default, and raw), .bag in the ROS1 layout
FORMATS = [(".db3", True), (".db3", False), (".bag", True)]


@pytest.fixture(scope="module", params=FORMATS, ids=["db3", "db3-raw", "bag"])
def recording(request, tmp_path_factory):
    suffix, compress = request.param
    path = tmp_path_factory.mktemp("rec") / f"three{suffix}"
    assert write_recording(path, FRAMES, INTR, fps=30, compress=compress) == path
    return path


def assert_intrinsics_equal(got: Intrinsics, want: Intrinsics) -> None:
    assert (got.width, got.height) == (want.width, want.height)
    for name in ("fx", "fy", "ppx", "ppy", "depth_units"):
        assert getattr(got, name) == pytest.approx(getattr(want, name), abs=1e-4), name


def test_each_frame_reads_back_bit_exact(recording):
    for i, want in enumerate(FRAMES):
        image, intr = read_recording(recording, frame_index=i)
        assert image.dtype == np.uint16 and image.shape == (480, 640)
        assert image.flags.writeable and image.flags.owndata  # a copy, safe after the pipeline stops
        np.testing.assert_array_equal(image, want)
        assert_intrinsics_equal(intr, INTR)


def test_file_is_complete_right_after_writing(recording):
    assert count_depth_frames(recording) == len(FRAMES)
    head = recording.read_bytes()[:16]
    assert head.startswith(b"SQLite format 3\0" if recording.suffix == ".db3" else b"#ROSBAG V2.0")


def test_path_may_be_a_string(recording):
    image, _ = read_recording(str(recording))
    np.testing.assert_array_equal(image, FRAMES[0])


def test_frame_index_beyond_the_end_names_the_frame_count(recording):
    with pytest.raises(InputError, match=r"has 3 depth frames") as err:
        read_recording(recording, frame_index=3)
    assert str(recording) in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("bad", [-1, 1.5, True])
def test_frame_index_must_be_a_whole_number(recording, bad):
    with pytest.raises(InputError, match="frame index"):
        read_recording(recording, frame_index=bad)


def test_other_depth_units_and_intrinsics_survive(tmp_path):
    intr = Intrinsics(64, 48, 50.5, 51.25, 31.5, 23.75, 0.0001)
    frame = np.arange(64 * 48, dtype=np.uint16).reshape(48, 64)
    for suffix in (".db3", ".bag"):
        image, got = read_recording(write_recording(tmp_path / f"small{suffix}", [frame], intr, fps=15))
        np.testing.assert_array_equal(image, frame)
        assert got == intr  # float32 storage is given back as the decimal that was written


@pytest.mark.parametrize("suffix", [".bag", ".db3"])
def test_missing_file(tmp_path, suffix):
    path = tmp_path / f"nope{suffix}"
    with pytest.raises(InputError, match="no such file") as err:
        read_recording(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize("suffix", [".bag", ".db3"])
def test_garbage_file_is_an_input_error_not_a_runtime_error(tmp_path, suffix):
    path = tmp_path / f"garbage{suffix}"
    path.write_bytes(np.random.default_rng(7).bytes(4096))
    with pytest.raises(InputError, match="not a readable RealSense recording") as err:
        read_recording(path)
    assert type(err.value) is InputError and str(path) in str(err.value)
    assert "\n" not in str(err.value)


def test_empty_file(tmp_path):
    path = tmp_path / "empty.bag"
    path.write_bytes(b"")
    with pytest.raises(InputError, match="not a readable RealSense recording"):
        read_recording(path)


def test_wrong_suffix_for_the_content_says_rename(tmp_path, recording):
    other = ".bag" if recording.suffix == ".db3" else ".db3"
    renamed = tmp_path / f"renamed{other}"
    renamed.write_bytes(recording.read_bytes())
    with pytest.raises(InputError, match=f"rename it to \\{recording.suffix}"):
        read_recording(renamed)


def test_not_a_recording_suffix(tmp_path):
    path = tmp_path / "depth.npy"
    np.save(path, FRAMES[0])
    with pytest.raises(InputError, match=r"expected a \.db3 or \.bag"):
        read_recording(path)


def test_a_folder_is_not_a_recording(tmp_path):
    folder = tmp_path / "dir.bag"
    folder.mkdir()
    with pytest.raises(InputError, match="not a file"):
        read_recording(folder)


def record_with_pyrealsense2(path, stream: str, n_frames: int):
    """A small recording made directly with pyrealsense2's software device and recorder."""
    import pyrealsense2 as rs

    device = rs.software_device()
    sensor = device.add_sensor("RGB Camera" if stream == "color" else "Stereo Module")
    ri = rs.intrinsics()
    ri.width, ri.height, ri.fx, ri.fy, ri.ppx, ri.ppy = 64, 48, 50.0, 50.0, 32.0, 24.0
    ri.model, ri.coeffs = rs.distortion.brown_conrady, [0.0] * 5
    vs = rs.video_stream()
    vs.index, vs.uid, vs.width, vs.height, vs.fps, vs.intrinsics = 0, 0, 64, 48, 30, ri
    if stream == "color":
        vs.type, vs.bpp, vs.fmt, shape, dtype = rs.stream.color, 3, rs.format.rgb8, (48, 64, 3), np.uint8
    else:
        vs.type, vs.bpp, vs.fmt, shape, dtype = rs.stream.depth, 2, rs.format.z16, (48, 64), np.uint16
    profile = sensor.add_video_stream(vs)
    recorder = rs.recorder(str(path), device, False)
    sensor.open(profile)
    sensor.start(lambda _f: None)
    for i in range(n_frames):
        f = rs.software_video_frame()
        f.pixels = np.full(shape, 10 * i, dtype)
        f.bpp, f.stride, f.timestamp, f.frame_number = vs.bpp, 64 * vs.bpp, i * 33.3, i
        f.domain, f.profile = rs.timestamp_domain.hardware_clock, profile.as_video_stream_profile()
        sensor.on_video_frame(f)
    sensor.stop()
    sensor.close()
    del recorder  # flushes and closes the database
    return path


def test_recording_without_depth_stream(tmp_path):
    path = record_with_pyrealsense2(tmp_path / "color_only.db3", "color", 2)
    with pytest.raises(InputError, match="no depth stream") as err:
        read_recording(path)
    assert "color" in str(err.value)


def test_recording_without_frames(tmp_path):
    path = record_with_pyrealsense2(tmp_path / "no_frames.db3", "depth", 0)
    with pytest.raises(InputError, match="no frames were recorded"):
        read_recording(path)


def test_pyrealsense2_missing_gives_install_advice(monkeypatch, recording):
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # makes `import pyrealsense2` fail
    with pytest.raises(InputError, match=r"pip install pyrealsense2") as err:
        read_recording(recording)
    assert "libusb-1.0-0" in str(err.value)


@pytest.mark.parametrize(
    ("frames", "match"),
    [
        ([FRAMES[0].astype(np.float32)], "dtype float32"),
        ([FRAMES[0][:, :320]], "shape"),
        ([], "no frames"),
    ],
    ids=["dtype", "shape", "empty"],
)
def test_writer_rejects_bad_frames(tmp_path, frames, match):
    with pytest.raises(InputError, match=match):
        write_recording(tmp_path / "bad.db3", frames, INTR)
    assert not (tmp_path / "bad.db3").exists()


def test_writer_rejects_bad_paths_and_fps(tmp_path):
    with pytest.raises(InputError, match=r"\.db3 \(rosbag2\) or \.bag"):
        write_recording(tmp_path / "x.mp4", FRAMES[:1], INTR)
    with pytest.raises(InputError, match="does not exist"):
        write_recording(tmp_path / "no" / "x.db3", FRAMES[:1], INTR)
    with pytest.raises(InputError, match="fps"):
        write_recording(tmp_path / "x.db3", FRAMES[:1], INTR, fps=0)


def test_writer_replaces_an_existing_file(tmp_path):
    for suffix in (".db3", ".bag"):
        path = tmp_path / f"again{suffix}"
        write_recording(path, FRAMES, INTR)
        write_recording(path, FRAMES[2:], INTR)
        assert count_depth_frames(path) == 1
        np.testing.assert_array_equal(read_recording(path)[0], FRAMES[2])


def test_many_closely_recorded_frames_are_all_played(tmp_path):
    """The recorder stamps messages by arrival (microseconds apart); playback must still drop none."""
    intr = Intrinsics(64, 48, 50.0, 50.0, 32.0, 24.0, 0.001)
    frames = [np.full((48, 64), i, np.uint16) for i in range(300)]
    path = write_recording(tmp_path / "burst.db3", frames, intr, compress=False)
    assert count_depth_frames(path) == 300
    assert int(read_recording(path, 0)[0][0, 0]) == 0
    assert int(read_recording(path, 299)[0][0, 0]) == 299


def test_stopping_mid_file_again_and_again_does_not_crash(tmp_path):
    """pyrealsense2 2.59 can crash the process (SIGSEGV, "pure virtual method called") when a playback
    device is freed while its thread still winds down after pipeline.stop(). Without the drain in
    read_recording, 300 reads of frame 0 killed 11 processes of 12 (1 of 10 at 150 reads once the
    context was shared). A child process runs them, so that a crash fails this test, not the session."""
    path = write_recording(tmp_path / "stop.db3", FRAMES, INTR, compress=False)
    script = (
        "import sys\n"
        "from suregrip.devices.realsense_recording import read_recording\n"
        "for _ in range(300):\n"
        "    read_recording(sys.argv[1], 0)\n"
        "print('ok')\n"
    )
    done = subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "ok", (done.returncode, done.stderr[-2000:])


def cut_depth_frames(path, numbers: set[int]) -> None:
    """Delete the depth image messages of these frame numbers from a rosbag2 file, keeping their metadata.

    rosbag2 is SQLite (topics, messages); a frame's image and metadata messages share its timestamp.
    The file's index still lists the frames; playback can no longer deliver them.
    """
    import re
    import sqlite3

    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    with sqlite3.connect(path) as db:
        topics = dict(db.execute("SELECT name, id FROM topics"))
        meta_id = next(i for name, i in topics.items() if name.endswith("Depth_0/image/metadata"))
        data_id = next(i for name, i in topics.items() if re.search(r"Depth_0/image/data", name))
        doomed = [stamp for stamp, raw in db.execute("SELECT timestamp, data FROM messages WHERE topic_id = ?",
                                                      (meta_id,))
                  if int(re.search(r"Frame number=(\d+)", store.deserialize_cdr(raw, "std_msgs/msg/String").data)
                         .group(1)) in numbers]
        assert len(doomed) == len(numbers)
        for stamp in doomed:
            assert db.execute("DELETE FROM messages WHERE topic_id = ? AND timestamp = ?",
                              (data_id, stamp)).rowcount == 1


def test_frames_missing_from_playback_are_named_not_skipped(tmp_path):
    """A frame the index lists but playback cannot deliver is an InputError naming it, never a neighbour."""
    frames = synthetic_frames(6)
    path = write_recording(tmp_path / "cut.db3", frames, INTR, fps=30, compress=False)
    cut_depth_frames(path, {2, 4})
    assert count_depth_frames(path) == 6                       # what the file says it holds
    for index in (0, 3, 5):                                    # the frames still there are themselves
        np.testing.assert_array_equal(read_recording(path, index)[0], frames[index])
    for index, missing in ((2, "2"), (4, "2, 4")):
        with pytest.raises(InputError) as err:
            read_recording(path, index)
        message = str(err.value)
        assert str(path) in message and "of the 6 depth frames" in message and "\n" not in message
        assert f"missing frame numbers: {missing}." in message
