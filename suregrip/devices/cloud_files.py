"""Point clouds from files: PCD (pypcd4) and PLY (plyfile), as (N, 3) float64 millimetres.

The x, y, z fields are read and nothing else; points with a non-finite coordinate are dropped.
Units: metres unless the cloud's extent says millimetres (a cloud spanning more than 50 units);
``units_m`` overrides.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from suregrip.errors import InputError

CLOUD_SUFFIXES = (".pcd", ".ply")


def _first_line(exc: Exception) -> str:
    """A reader's error in one line (pydantic's, inside pypcd4, spans many)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _read_pcd(path: Path) -> np.ndarray:
    from pypcd4 import PointCloud

    try:
        pc = PointCloud.from_path(path)
    except Exception as exc:         # pypcd4 raises plain exceptions of several kinds on a bad header
        raise InputError(f"{path}: not a readable PCD file ({_first_line(exc)}); give a PCD v0.7 point cloud") from None
    missing = [f for f in ("x", "y", "z") if f not in pc.fields]
    if missing:
        raise InputError(f"{path}: PCD fields {list(pc.fields)} lack {', '.join(missing)}; a cloud needs x, y, z")
    return np.asarray(pc.numpy(("x", "y", "z")), np.float64)


def _read_ply(path: Path) -> np.ndarray:
    from plyfile import PlyData

    try:
        ply = PlyData.read(str(path))
    except Exception as exc:         # plyfile raises PlyParseError, ValueError, ... on a bad file
        raise InputError(f"{path}: not a readable PLY file ({_first_line(exc)}); give a PLY point cloud") from None
    if "vertex" not in ply:
        raise InputError(f"{path}: PLY file has no 'vertex' element; a cloud needs vertices with x, y, z")
    v = ply["vertex"]
    names = v.data.dtype.names or ()
    missing = [f for f in ("x", "y", "z") if f not in names]
    if missing:
        raise InputError(f"{path}: PLY vertices lack {', '.join(missing)}; a cloud needs x, y, z")
    return np.column_stack([np.asarray(v[f], np.float64) for f in ("x", "y", "z")])


def load_cloud_mm(path: str | Path, units_m: float | None = None) -> np.ndarray:
    """(N, 3) finite points in mm from a .pcd or .ply file."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such point cloud file")
    suffix = p.suffix.lower()
    if suffix not in CLOUD_SUFFIXES:
        raise InputError(f"{p}: a point cloud must be .pcd or .ply, not {suffix or 'no suffix'}")
    pts = _read_pcd(p) if suffix == ".pcd" else _read_ply(p)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if len(pts) < 100:
        raise InputError(f"{p}: only {len(pts)} finite points; a wall needs a cloud of at least 100")
    if units_m is None:
        units_m = 0.001 if float(np.ptp(pts, axis=0).max()) > 50.0 else 1.0
    if not (1e-6 <= units_m <= 1.0):
        raise InputError(f"{p}: units of {units_m} m per cloud unit are implausible (metres: 1, mm: 0.001)")
    return pts * (units_m * 1000.0)
