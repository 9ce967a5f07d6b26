"""Hostile detect inputs: each is one line on stderr and exit 2, never a traceback, a hang or a huge allocation."""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest

from suregrip.cli import main
from suregrip.sim import scenes

INTR = {"width": 640, "height": 480, "fx": 384.2, "fy": 384.2, "ppx": 319.5, "ppy": 236.4, "depth_units": 0.001}


@pytest.fixture(scope="module")
def frame() -> np.ndarray:
    return scenes.fig7_scene().frame(None, 0)


def detect(capsys, *args: str) -> tuple[int, list[str]]:
    code = main(["detect", *map(str, args)])
    return code, capsys.readouterr().err.strip().splitlines()


def with_sidecar(tmp_path: Path, depth: np.ndarray, side: dict | str, name: str = "f.npy") -> Path:
    p = tmp_path / name
    np.save(p, depth)
    (tmp_path / f"{name}.json").write_text(side if isinstance(side, str) else json.dumps(side))
    return p


@pytest.mark.parametrize(("change", "fragment"), [
    ({"fx": 1.0}, "horizontal field of view of 179.6°"),
    ({"fx": True}, "fx must be a number, got True"),
    ({"fy": 38420.0}, "vertical field of view of 0.7°"),
    ({"fx": 384.2, "fy": 3842.0}, "differ 10.0-fold"),
    ({"ppx": 900.0}, "principal point"),
])
def test_implausible_intrinsics(tmp_path, capsys, frame, change, fragment):
    code, err = detect(capsys, with_sidecar(tmp_path, frame, {**INTR, **change}))
    assert code == 2 and len(err) == 1 and fragment in err[0], err


def test_a_header_declaring_a_huge_shape_is_refused_before_loading(tmp_path, capsys):
    p = tmp_path / "huge.npy"
    with open(p, "wb") as fh:                       # a valid .npy header for 100000 x 100000 uint16, no data
        np.lib.format.write_array_header_1_0(fh, {"descr": "<u2", "fortran_order": False, "shape": (100000, 100000)})
    code, err = detect(capsys, p, "--intrinsics", "384,384,320,240")
    assert code == 2 and len(err) == 1 and "100000x100000 frame is larger than any depth camera's" in err[0]


def test_a_png_of_16000_squared_is_refused_from_its_header(tmp_path, capsys):
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((8, 8), np.uint16))
    data = bytearray(small.read_bytes())
    data[16:24] = (16000).to_bytes(4, "big") * 2    # IHDR width, height (its CRC no longer matches: not read)
    big = tmp_path / "big.png"
    big.write_bytes(bytes(data))
    code, err = detect(capsys, big, "--intrinsics", "384,384,320,240")
    assert code == 2 and len(err) == 1 and "16000x16000 frame is larger" in err[0]


@pytest.mark.parametrize(("value", "fragment"), [(1e30, "depth values up to 1e+30"), (np.inf, "infinite depth")])
def test_float_depths_out_of_any_range(tmp_path, capsys, frame, value, fragment):
    depth = frame.astype(np.float32)
    depth[10, 10] = value
    code, err = detect(capsys, with_sidecar(tmp_path, depth, INTR))
    assert code == 2 and len(err) == 1 and fragment in err[0], err


def test_a_sidecar_nested_100000_deep(tmp_path, capsys, frame):
    code, err = detect(capsys, with_sidecar(tmp_path, frame, "[" * 100_000 + "]" * 100_000))
    assert code == 2 and len(err) == 1 and "nested too deeply" in err[0], err


def test_a_fifo_is_refused_without_reading_it(tmp_path, capsys):
    fifo = tmp_path / "depth.npy"
    os.mkfifo(fifo)
    result: list = []
    worker = threading.Thread(target=lambda: result.append(detect(capsys, fifo)), daemon=True)
    worker.start()
    worker.join(timeout=60)                         # a hang bound: opening a FIFO for reading blocks forever
    if worker.is_alive():                           # unblock it before failing, so the session can end
        with open(fifo, "wb"):
            pass
        pytest.fail("labrun detect blocked on a FIFO")
    code, err = result[0]
    assert code == 2 and len(err) == 1 and "not a regular file" in err[0]


def test_a_gripper_with_an_infinite_angle(tmp_path, capsys, frame):
    grip = tmp_path / "grip.yaml"
    grip.write_text("gripper:\n  name: bad\n  finger_count: 10\n  closed_deg: 1e400\n")
    code, err = detect(capsys, with_sidecar(tmp_path, frame, INTR), "--gripper", grip)
    assert code == 2 and len(err) == 1 and "closed_deg" in err[0], err
