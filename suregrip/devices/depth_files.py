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

RECORDING_SUFFIXES = (".bag", ".db3")


@dataclass(frozen=True)
class DepthImage:
    depth: np.ndarray            # 2-D, depth units (uint16 from cameras; float allowed, NaN = no depth)
    intr: Intrinsics
    pose: CameraPose | None
    source: Path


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


def _read_sidecar(path: Path) -> dict:
    side = sidecar_path(path)
    if not side.is_file():
        return {}
    try:
        data = json.loads(side.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{side}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise InputError(f"{side}: expected a JSON object with width, height, fx, fy, ppx, ppy, depth_units")
    return data


def _load_array(path: Path, frame: int | None) -> np.ndarray:
    suffix = path.suffix.lower()
    if suffix == ".npy":
        try:
            arr = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            raise InputError(f"{path}: not a readable .npy array ({exc})") from None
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
    if np.issubdtype(arr.dtype, np.floating) and np.any(arr[np.isfinite(arr)] < 0):
        raise InputError(f"{path}: negative depth values; expected depth units >= 0 (0 or NaN = no depth)")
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
    pose = None
    if pose_file is not None:
        pose = load_pose_file(pose_file)
    elif "camera_pose" in side:
        pose = _pose(side["camera_pose"], sidecar_path(p))
    return DepthImage(depth, intr, pose, p)


def load_pose_file(path: str | Path) -> CameraPose:
    """A pose JSON {"position_mm": [x, y, z], "rotation": 3x3} (camera- or cloud-to-world)."""
    pf = Path(path)
    if not pf.is_file():
        raise InputError(f"{pf}: pose file not found")
    try:
        pose_data = json.loads(pf.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{pf}: not valid JSON ({exc})") from None
    return _pose(pose_data, pf)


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

        if not cv2.imwrite(str(p), depth.astype(np.uint16)):
            raise InputError(f"{p}: could not write the PNG")
    else:
        raise InputError(f"{p}: write depth as .npy or .png")
    side = intr.to_dict()
    if pose is not None:
        side["camera_pose"] = pose.to_dict()
    side.update(extra or {})
    sidecar_path(p).write_text(json.dumps(side, indent=1))
    return p
