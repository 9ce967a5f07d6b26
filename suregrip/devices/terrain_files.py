"""Terrain maps and poses files on disk (docs/contracts.md §4.7).

A poses file is a JSON list [{"file": "f1.npy", "position_mm": [x, y, z], "rotation": 3x3}] of
camera-to-world poses; "file" is relative to the poses file's folder. A map is MAP.npy (float32
relief in mm, NaN = unseen) with a sidecar MAP.npy.json {"kind": "heightmap", "cell_mm",
"origin_mm", "views": "MAP.views.npy", "spread": "MAP.spread.npy"} and the per-cell view counts
(uint16) and sample spreads (float32, mm) beside it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from suregrip.devices.depth_files import DepthImage, load_depth, sidecar_path
from suregrip.errors import InputError
from suregrip.geometry import CameraPose
from suregrip.perception.terrain_map import VIRTUAL_DISTANCE_MM, DepthView, TerrainMap

HEIGHTMAP_KIND = "heightmap"


def _beside(path: Path, what: str) -> Path:
    """MAP.npy -> MAP.<what>.npy"""
    name = path.name[:-4] if path.name.lower().endswith(".npy") else path.name
    return path.with_name(f"{name}.{what}.npy")


def save_map(path: str | Path, tmap: TerrainMap, extra: dict | None = None) -> Path:
    """Write MAP.npy, MAP.npy.json, MAP.views.npy and MAP.spread.npy."""
    p = Path(path)
    if p.suffix.lower() != ".npy":
        raise InputError(f"{p}: write a terrain map as .npy")
    p.parent.mkdir(parents=True, exist_ok=True)
    views, spread = _beside(p, "views"), _beside(p, "spread")
    np.save(p, tmap.relief_mm.astype(np.float32))
    np.save(views, tmap.views.astype(np.uint16))
    np.save(spread, tmap.spread_mm.astype(np.float32))
    side = {"kind": HEIGHTMAP_KIND, "cell_mm": tmap.cell_mm, "origin_mm": [float(v) for v in tmap.origin_mm],
            "views": views.name, "spread": spread.name, "summary": tmap.summary()}
    side.update(extra or {})
    sidecar_path(p).write_text(json.dumps(side, indent=1))
    return p


def is_heightmap_sidecar(side: dict) -> bool:
    return isinstance(side, dict) and side.get("kind") == HEIGHTMAP_KIND


def load_map(path: str | Path, side: dict | None = None) -> TerrainMap:
    """Read a terrain map and its view counts (and spreads when present)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    side_p = sidecar_path(p)
    if side is None:
        if not side_p.is_file():
            raise InputError(f"{p}: no sidecar {side_p.name}; a terrain map needs {{'kind': 'heightmap', ...}}")
        try:
            side = json.loads(side_p.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"{side_p}: not valid JSON ({exc})") from None
    if not is_heightmap_sidecar(side):
        raise InputError(f"{side_p}: not a terrain map sidecar (expected \"kind\": \"heightmap\")")
    try:
        cell = float(side["cell_mm"])
        origin = tuple(float(v) for v in side["origin_mm"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{side_p}: a heightmap sidecar needs cell_mm (number) and origin_mm [x, y] ({exc})") from None
    if len(origin) != 2 or not np.all(np.isfinite(origin)) or not (np.isfinite(cell) and cell > 0):
        raise InputError(f"{side_p}: cell_mm must be > 0 and origin_mm two finite numbers")
    try:
        relief = np.load(p, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise InputError(f"{p}: not a readable .npy array ({exc})") from None
    if relief.ndim != 2 or relief.dtype.kind != "f":
        raise InputError(f"{p}: a terrain map is a 2-D float array of relief in mm, got {relief.dtype} {relief.shape}")

    def companion(key: str, dtype, default):
        name = side.get(key)
        if name is None:
            return default
        q = p.with_name(str(name))
        if not q.is_file():
            raise InputError(f"{side_p}: {key} file {q} not found")
        try:
            arr = np.load(q, allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            raise InputError(f"{q}: not a readable .npy array ({exc})") from None
        if arr.shape != relief.shape:
            raise InputError(f"{q}: shape {arr.shape} differs from the map's {relief.shape}")
        return arr.astype(dtype)

    seen = np.isfinite(relief)
    views = companion("views", np.uint16, seen.astype(np.uint16))
    spread = companion("spread", np.float32, np.where(seen, 0, np.nan).astype(np.float32))
    return TerrainMap(relief.astype(np.float32), views, spread, (origin[0], origin[1]), cell)


def map_as_depth_image(path: Path, side: dict, distance_mm: float = VIRTUAL_DISTANCE_MM) -> DepthImage:
    """A terrain map as the depth frame of its virtual near-orthographic camera (for `labrun detect`)."""
    tmap = load_map(path, side)
    try:
        depth, intr, pose = tmap.as_depth_frame(distance_mm)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    return DepthImage(depth, intr, pose, path, terrain=tmap)


def read_poses(path: str | Path) -> list[tuple[Path, CameraPose]]:
    """A poses file: (frame path resolved against the poses file's folder, camera-to-world pose) per entry."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: poses file not found")
    try:
        data = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: not valid JSON ({exc})") from None
    if not isinstance(data, list) or not data:
        raise InputError(f"{p}: expected a non-empty JSON list of {{'file', 'position_mm', 'rotation'}}")
    out = []
    for i, entry in enumerate(data):
        where = f"{p}: entry {i + 1}"
        if not isinstance(entry, dict) or not isinstance(entry.get("file"), str):
            raise InputError(f"{where}: expected {{'file': 'f1.npy', 'position_mm': [x, y, z], 'rotation': 3x3}}")
        try:
            pose = CameraPose.from_dict(entry)
        except InputError as exc:
            raise InputError(f"{where} ({entry['file']}): {exc}") from None
        out.append(((p.parent / entry["file"]), pose))
    return out


def _frame_list(frames: list[Path] | None, entries: list[tuple[Path, CameraPose]]) -> list[Path]:
    """The frames of a map: those given, else the poses file's own list."""
    if frames:
        return [Path(f) for f in frames]
    if not entries:
        raise InputError("labrun map: give depth frames, or a --poses file that lists them")
    return [f for f, _ in entries]


def map_frames(frames: list[Path] | None, poses_file: Path | None) -> list[Path]:
    """The frame files load_views reads for these arguments."""
    return _frame_list(frames, read_poses(poses_file) if poses_file is not None and not frames else [])


def load_views(frames: list[Path] | None, poses_file: Path | None) -> list[DepthView]:
    """Depth frames with their intrinsics (sidecars) and camera-to-world poses.

    Poses come from the poses file (matched to frames by resolved path, else by file name) or,
    without one, from each frame's sidecar "camera_pose". No frames: the poses file's own list.
    """
    entries = read_poses(poses_file) if poses_file is not None else []
    frames = _frame_list(frames, entries)
    by_path = {f.resolve(): pose for f, pose in entries}
    by_name: dict[str, list[CameraPose]] = {}
    for f, pose in entries:
        by_name.setdefault(f.name, []).append(pose)
    views = []
    for frame in frames:
        frame = Path(frame)
        if not frame.exists():
            raise InputError(f"{frame}: frame not found")
        if is_heightmap_sidecar(_side(frame)):
            raise InputError(f"{frame}: is a terrain map, not a depth frame")
        image = load_depth(frame)
        pose = by_path.get(frame.resolve())
        if pose is None and len(by_name.get(frame.name, [])) == 1:
            pose = by_name[frame.name][0]
        if pose is None and not entries:
            pose = image.pose
        if pose is None:
            where = f"the poses file {poses_file}" if entries else f"its sidecar {sidecar_path(frame).name}"
            raise InputError(f"{frame}: no camera pose for this frame in {where}")
        views.append(DepthView(image.depth, image.intr, pose))
    return views


def _side(path: Path) -> dict:
    side = sidecar_path(path)
    try:
        data = json.loads(side.read_text()) if side.is_file() else {}
    except (json.JSONDecodeError, UnicodeDecodeError):
        return {}
    return data if isinstance(data, dict) else {}


__all__ = ["HEIGHTMAP_KIND", "is_heightmap_sidecar", "load_map", "load_views", "map_as_depth_image",
           "map_frames", "read_poses", "save_map"]
