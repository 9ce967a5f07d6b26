"""A depth frame checked against its intrinsics and turned into float32 millimetres, the one form detection
works on (a uint16 frame in depth units and the same frame given as float32 mm become the same array)."""

from __future__ import annotations

import cv2
import numpy as np

from suregrip.errors import InputError
from suregrip.geometry import Intrinsics

NO_DEPTH = "depth frame has no valid pixels (all zero or NaN)"
#: the nearest depth a frame's wall may lie at, mm. No RealSense D4xx measures this close (the D405, the nearest,
#: from about 70 mm; a D435 from about 100-280 mm with the resolution), so a frame whose measured depths all lie
#: below it is in other units — typically float metres read as the mm (float) or counts (uint16) it should hold —
#: not a wall a finger's width from the lens. Well below every camera's minimum, so no real frame trips it.
MIN_DEPTH_MM = 20.0


def check_depth_range(depth_raw: np.ndarray, intr: Intrinsics) -> None:
    """Refuse a frame whose measured depths (finite, > 0, in mm by the intrinsics' depth units) are all below
    MIN_DEPTH_MM: detection on it would find a wall at 0 mm and nothing on it."""
    d = np.asarray(depth_raw)
    if d.dtype.kind not in "iuf" or d.size == 0:
        return
    largest = np.fmax.reduce(d, axis=None) if d.dtype.kind == "f" else d.max()    # fmax: NaN only if all are
    if not largest > 0:
        return                                   # no depth at all: NO_DEPTH, said where the pixels are counted
    largest_mm = float(largest) * intr.depth_scale_mm
    if largest_mm >= MIN_DEPTH_MM:
        return
    if d.dtype.kind == "f":
        hint = ("it looks like metres: give depth in mm (metres x 1000), or uint16 counts with the sidecar's "
                "depth_units")
    else:
        hint = f"check depth_units ({intr.depth_units:g} m per count) and that the frame holds depth counts"
    raise InputError(f"depth frame: every measured depth is below {MIN_DEPTH_MM:g} mm (the largest is "
                     f"{largest_mm:.3g} mm), nearer than a depth camera measures; {hint}")


def depth_to_mm(depth_raw: np.ndarray, intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Raw z16 (or float depth units) to float32 mm (0 where unmeasured) with the valid-pixel mask;
    rejects non-depth."""
    d = check_layout(depth_raw, intr)
    z = d.astype(np.float32)          # a copy, also of a float32 frame: written below
    scale = np.float32(intr.depth_scale_mm)
    if scale != 1:
        z *= scale
    valid = np.isfinite(z)
    valid &= z > 0
    if not valid.any():
        raise InputError(NO_DEPTH)
    # 0 where unmeasured (NaN, inf, <= 0): a masked bitwise copy (a boolean assignment is ~10x slower)
    return cv2.bitwise_and(z, z, mask=valid.view(np.uint8)), valid


def check_layout(depth_raw: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """The frame as an array, if it is a 2-D numeric image of the intrinsics' size; whether it holds any depth is
    left to the caller, which counts its pixels anyway."""
    d = np.asarray(depth_raw)
    if d.ndim != 2:
        raise InputError(f"depth frame must be a 2-D image, got shape {d.shape}")
    if d.shape != (intr.height, intr.width):
        raise InputError(
            f"depth frame is {d.shape[1]}x{d.shape[0]} but the intrinsics say {intr.width}x{intr.height}"
        )
    if d.dtype.kind not in "iuf":
        raise InputError(f"depth frame has dtype {d.dtype}; expected uint16 depth units")
    return d

