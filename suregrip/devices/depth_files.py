"""Depth images on disk: .npy, 16-bit .png, RealSense recordings, with their intrinsics and pose.

Intrinsics come from the recording, from a sidecar `PATH.json`
{"width", "height", "fx", "fy", "ppx", "ppy", "depth_units", "camera_pose"?}, or from flags; flags win.
A terrain map (sidecar {"kind": "heightmap", ...}, docs/contracts.md §4.7) loads as the depth frame of its
virtual camera square to the wall (suregrip.devices.terrain_files).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from suregrip.errors import InputError
from suregrip.geometry import CameraPose, Intrinsics
from suregrip.perception.depth_frame import check_depth_range

RECORDING_SUFFIXES = (".bag", ".db3")
DEPTH_SUFFIXES = (".npy", ".png", *RECORDING_SUFFIXES)   # what load_depth reads
#: the largest frame read from a file: 16.8 M pixels (a D4xx frame is 1280 x 720 at most)
MAX_FRAME_PIXELS = 4096 * 4096
#: a sidecar or pose file larger than this is not one (they hold a dozen numbers)
MAX_JSON_BYTES = 1 << 20
#: a camera's field of view lies in this range (degrees, each axis), and its pixels are not far from square
FOV_RANGE_DEG = (1.0, 170.0)
FX_FY_RATIO_MAX = 2.0
#: the largest depth a z16 frame can say, in depth units
MAX_DEPTH_UNITS = 65535


@dataclass(frozen=True)
class DepthImage:
    depth: np.ndarray            # 2-D, depth units (uint16 from cameras; float allowed, NaN = no depth)
    intr: Intrinsics
    pose: CameraPose | None
    source: Path
    terrain: object | None = None  # the TerrainMap a map file holds (the frame is its virtual camera's), else None


def sidecar_path(path: Path) -> Path:
    return path.with_name(path.name + ".json")


def parse_intrinsics_flag(text: str) -> tuple[float, float, float, float]:
    parts = [p.strip() for p in text.split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise InputError(f"--intrinsics {text!r}: expected four numbers fx,fy,ppx,ppy (e.g. 384.2,384.2,319.5,236.4)"
                         ) from None
    if len(values) != 4:
        raise InputError(f"--intrinsics {text!r}: expected four numbers fx,fy,ppx,ppy, got {len(values)}")
    return values  # type: ignore[return-value]


def read_json_file(path: Path, what: str) -> object:
    """A small JSON file: regular, at most MAX_JSON_BYTES, nested no deeper than Python's parser goes."""
    if not path.is_file():
        raise InputError(f"{path}: {what} not found (or not a regular file)")
    if path.stat().st_size > MAX_JSON_BYTES:
        raise InputError(f"{path}: {path.stat().st_size} bytes is too large for a {what} (at most {MAX_JSON_BYTES})")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from None
    except RecursionError:
        raise InputError(f"{path}: JSON nested too deeply to be a {what}") from None


def _read_sidecar(path: Path) -> dict:
    side = sidecar_path(path)
    if not side.exists():
        return {}
    data = read_json_file(side, "sidecar")
    if not isinstance(data, dict):
        raise InputError(f"{side}: expected a JSON object with width, height, fx, fy, ppx, ppy, depth_units")
    return data


def made_by_simulator(path: str | Path) -> bool:
    """Whether a depth file holds frames SureGrip's simulator rendered, not a camera's: its sidecar
    says `"simulated": true` (labrun render, a run's frames from a simulated camera; frames rendered
    before that mark say it in their `truth`), or a recording's camera is the simulated D435i (labrun
    record of a simulated rig). A playback of it is then a simulated camera, wherever its data appear.
    A file without a sidecar (a point cloud, a camera's PNG) is not."""
    p = Path(path)
    if p.suffix.lower() in RECORDING_SUFFIXES:
        from suregrip.devices.realsense_recording import SIMULATED_CAMERA_NAME, camera_name

        return camera_name(p).startswith(SIMULATED_CAMERA_NAME)
    side = _read_sidecar(p)
    flag = side.get("simulated")
    if flag is not None and not isinstance(flag, bool):     # "yes", 1, "true": said, not read as a camera's
        raise InputError(f"{sidecar_path(p)}: simulated must be true or false (JSON), got {flag!r}")
    truth = side.get("truth")
    return side.get("simulated") is True or (isinstance(truth, dict) and truth.get("simulated") is True)


def _npy_shape(path: Path) -> tuple[int, ...]:
    """The shape a .npy header declares, read before any data is."""
    try:
        with open(path, "rb") as fh:
            version = np.lib.format.read_magic(fh)
            readers = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}
            if version not in readers:
                raise ValueError(f".npy format version {version[0]}.{version[1]} (1.0 and 2.0 are read)")
            shape, _, _ = readers[version](fh)
    except (ValueError, OSError, EOFError, SyntaxError) as exc:
        raise InputError(f"{path}: not a readable .npy array ({exc})") from None
    return tuple(int(n) for n in shape)


def _png_shape(path: Path) -> tuple[int, int]:
    """(height, width) from a PNG's IHDR chunk, read before the image is decoded."""
    with open(path, "rb") as fh:
        head = fh.read(24)
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise InputError(f"{path}: not a readable PNG image")
    return int.from_bytes(head[20:24], "big"), int.from_bytes(head[16:20], "big")


def _check_frame_size(path: Path, height: int, width: int) -> None:
    if height * width > MAX_FRAME_PIXELS:
        raise InputError(f"{path}: a {width}x{height} frame is larger than any depth camera's "
                         f"({MAX_FRAME_PIXELS:,} pixels at most); give one depth frame")


def _load_array(path: Path, frame: int | None) -> np.ndarray:
    suffix = path.suffix.lower()
    if suffix == ".npy":
        shape = _npy_shape(path)
        if len(shape) in (2, 3):
            _check_frame_size(path, *shape[-2:])
        try:
            arr = np.load(path, allow_pickle=False, mmap_mode="r")   # a stack is read one frame at a time
        except (ValueError, OSError, EOFError) as exc:
            raise InputError(f"{path}: not a readable .npy array ({exc})") from None
        if arr.ndim == 3 and arr.shape[-1] in (3, 4) and arr.shape[0] > arr.shape[-1]:
            raise InputError(f"{path}: an array of shape {tuple(arr.shape)} is a colour image (channels last), not "
                             "depth; give one 2-D depth frame (rows x columns) or a stack (frames x rows x columns)")
        if arr.ndim == 3:
            if frame is None:
                frame = 0
            if not 0 <= frame < arr.shape[0]:
                raise InputError(f"{path}: --frame {frame} is out of range; the stack holds {arr.shape[0]} frames")
            arr = arr[frame]
        elif frame not in (None, 0):
            raise InputError(f"{path}: --frame {frame} given, but the file holds a single frame")
    elif suffix == ".png":
        import cv2

        if frame not in (None, 0):
            raise InputError(f"{path}: --frame {frame} given, but a PNG holds a single frame")

        _check_frame_size(path, *_png_shape(path))
        arr = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if arr is None:
            raise InputError(f"{path}: not a readable PNG image")
        if arr.dtype != np.uint16 or arr.ndim != 2:
            raise InputError(f"{path}: a depth PNG must be 16-bit single-channel; this one is "
                             f"{arr.dtype} with shape {arr.shape}")
    else:
        raise InputError(f"{path}: unknown depth file type {suffix!r}; use .npy, 16-bit .png, .bag or .db3")
    if arr.ndim != 2:
        raise InputError(f"{path}: depth must be a 2-D image (or a stack of them), got shape {arr.shape}")
    if arr.dtype == np.bool_ or not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
        raise InputError(f"{path}: depth has dtype {arr.dtype}; expected uint16 depth units")
    if np.issubdtype(arr.dtype, np.integer) and arr.dtype != np.uint16:
        if arr.size and (arr.min() < 0 or arr.max() > 65535):
            raise InputError(f"{path}: depth values outside 0..65535; expected uint16 depth units")
        arr = arr.astype(np.uint16)
    arr = np.array(arr)                                    # off the memory map: one frame in memory
    if np.issubdtype(arr.dtype, np.floating):
        if np.isinf(arr).any():
            raise InputError(f"{path}: infinite depth values; expected depth units (0 or NaN = no depth)")
        seen = arr[np.isfinite(arr)]
        if seen.size and seen.min() < 0:
            raise InputError(f"{path}: negative depth values; expected depth units >= 0 (0 or NaN = no depth)")
        if seen.size and seen.max() > MAX_DEPTH_UNITS:
            raise InputError(f"{path}: depth values up to {seen.max():.3g} depth units; a depth camera's frame holds "
                             f"at most {MAX_DEPTH_UNITS} (check --depth-units and the file)")
    return arr


def load_depth(path: str | Path, intrinsics: tuple[float, float, float, float] | None = None,
               depth_units: float | None = None, frame: int | None = None,
               pose_file: str | Path | None = None) -> DepthImage:
    """One depth frame with everything needed to measure in it."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: file not found")
    if p.is_dir():
        raise InputError(f"{p}: is a folder; give a depth image (.npy, .png) or a recording (.bag, .db3)")
    if not p.is_file():
        raise InputError(f"{p}: not a regular file (a pipe or device?); give a depth image or recording on disk")
    side = _read_sidecar(p)
    if side.get("kind") == "heightmap":
        # a terrain map (docs/contracts.md §4.7): seen by its virtual camera square to the wall
        from suregrip.devices.terrain_files import map_as_depth_image

        given = [name for name, value in (("--intrinsics", intrinsics), ("--depth-units", depth_units),
                                          ("--frame", frame), ("--pose", pose_file)) if value is not None]
        if given:
            raise InputError(f"{p}: is a terrain map; {', '.join(given)} do not apply to it (its sidecar "
                             "gives cell_mm and origin_mm)")
        return map_as_depth_image(p, side)
    if p.suffix.lower() in RECORDING_SUFFIXES:
        from suregrip.devices.realsense_recording import read_recording

        depth, rec_intr = read_recording(p, frame or 0)
        base = rec_intr.to_dict()
    else:
        depth = _load_array(p, frame)
        base = {k: side[k] for k in ("width", "height", "fx", "fy", "ppx", "ppy", "depth_units") if k in side}
        base.setdefault("width", depth.shape[1])
        base.setdefault("height", depth.shape[0])
    if intrinsics is not None:
        base.update(zip(("fx", "fy", "ppx", "ppy"), intrinsics, strict=True))
    if depth_units is not None:
        base["depth_units"] = depth_units
    missing = [k for k in ("fx", "fy", "ppx", "ppy") if k not in base]
    if missing:
        raise InputError(f"{p}: no intrinsics ({', '.join(missing)} missing); give --intrinsics fx,fy,ppx,ppy "
                         f"or a sidecar {sidecar_path(p).name}")
    for name in ("width", "height", "fx", "fy", "ppx", "ppy", "depth_units"):
        if name in base and (isinstance(base[name], bool) or not isinstance(base[name], int | float)):
            raise InputError(f"{sidecar_path(p)}: {name} must be a number, got {base[name]!r}")
    try:
        intr = Intrinsics(int(base["width"]), int(base["height"]), float(base["fx"]), float(base["fy"]),
                          float(base["ppx"]), float(base["ppy"]), float(base.get("depth_units", 0.001)))
    except (TypeError, ValueError) as exc:
        raise InputError(f"{sidecar_path(p)}: intrinsics must be numbers ({exc})") from None
    except InputError as exc:
        raise InputError(f"{p}: {exc}") from None
    if depth.shape != (intr.height, intr.width):
        raise InputError(f"{p}: image is {depth.shape[1]}x{depth.shape[0]} but the intrinsics say "
                         f"{intr.width}x{intr.height}")
    _check_camera(p, intr)
    try:
        check_depth_range(depth, intr)
    except InputError as exc:
        raise InputError(f"{p}: {str(exc).removeprefix('depth frame: ')}") from None
    pose = None
    if pose_file is not None:
        pose = load_pose_file(pose_file)
        check_faces_wall(pose, Path(pose_file))
    elif "camera_pose" in side:
        pose = _pose(side["camera_pose"], sidecar_path(p))
        check_faces_wall(pose, sidecar_path(p))
    return DepthImage(depth, intr, pose, p)


def check_faces_wall(pose: CameraPose, where: Path | str) -> None:
    """A camera-to-world pose must put the camera in front of the wall (world z = 0, the gripper comes from
    +z) and look at it: else every depth lands behind the camera's wall (a wall 'at NaN mm', or holds a
    metre behind it) rather than on z = 0. Typically a world-to-camera pose, or one in metres' sign."""
    import math

    axis = pose.rotation[:, 2]                    # the optical axis in the world
    if not axis[2] < 0:
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(-axis[2])))))
        raise InputError(f"{where}: camera pose: the camera looks {tilt:.0f}° off the wall's normal, not at the "
                         "wall (world z = 0, seen from +z: the optical axis needs a negative world z); give the "
                         "camera-to-world pose (docs/contracts.md §3)")
    if pose.position_mm[2] < 0:
        raise InputError(f"{where}: camera pose: position_mm z = {pose.position_mm[2]:g} puts the camera behind "
                         "the wall (world z = 0; the camera is on the +z side); give the camera-to-world pose")


def _check_camera(path: Path, intr: Intrinsics) -> None:
    """Intrinsics a real camera can have: field of view and pixel shape (a typo in fx makes holds metres off)."""
    import math

    lo, hi = FOV_RANGE_DEG
    for axis, f, size in (("horizontal", intr.fx, intr.width), ("vertical", intr.fy, intr.height)):
        fov = math.degrees(2 * math.atan(size / (2 * f)))
        if not lo <= fov <= hi:
            raise InputError(f"{path}: fx={intr.fx:g}, fy={intr.fy:g} give a {axis} field of view of {fov:.1f}°, "
                             f"outside {lo:g}-{hi:g}°; check the intrinsics (pixels, not mm)")
    ratio = max(intr.fx, intr.fy) / min(intr.fx, intr.fy)
    if ratio > FX_FY_RATIO_MAX:
        raise InputError(f"{path}: fx={intr.fx:g} and fy={intr.fy:g} differ {ratio:.1f}-fold; a camera's pixels "
                         f"are near square (at most {FX_FY_RATIO_MAX:g}x): check the intrinsics")


def load_pose_file(path: str | Path) -> CameraPose:
    """A pose JSON {"position_mm": [x, y, z], "rotation": 3x3} (camera- or cloud-to-world)."""
    pf = Path(path)
    return _pose(read_json_file(pf, "pose file"), pf)


def _pose(data: object, where: Path) -> CameraPose:
    if not isinstance(data, dict):
        raise InputError(f"{where}: camera_pose must be {{'position_mm': [x, y, z], 'rotation': 3x3}}")
    try:
        return CameraPose.from_dict(data)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def save_depth(path: str | Path, depth: np.ndarray, intr: Intrinsics, pose: CameraPose | None = None,
               extra: dict | None = None) -> Path:
    """Write a z16 frame as .npy or 16-bit .png with its sidecar of intrinsics and pose."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    suffix = p.suffix.lower()
    if suffix == ".npy":
        np.save(p, depth.astype(np.uint16))
    elif suffix == ".png":
        import cv2

        ok, encoded = cv2.imencode(".png", depth.astype(np.uint16))
        if not ok:
            raise InputError(f"{p}: could not encode the frame as a 16-bit PNG")
        p.write_bytes(encoded.tobytes())    # a full disk is the OSError of this write, not cv2's False
    else:
        raise InputError(f"{p}: write depth as .npy or .png")
    side = intr.to_dict()
    if pose is not None:
        side["camera_pose"] = pose.to_dict()
    side.update(extra or {})
    sidecar_path(p).write_text(json.dumps(side, indent=1))
    return p
